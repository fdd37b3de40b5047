-- Own goals, one row each: what our robot that put the ball into our own
-- net was doing at its last touch (role and plan), and where it and the
-- ball were and how they moved then (the estimator's tracks, `frames`).
-- Own goals by plan counts the same goals.
SELECT g.log, g.t_s AS goal_t_s, g.last_touch_t_s, g.last_touch_robot_id AS robot_id, d.role, d.plan,
  ROUND(f.x_mm) AS x_mm, ROUND(f.y_mm) AS y_mm, ROUND(f.theta_rad, 2) AS theta_rad,
  ROUND(f.vx_mm_s) AS vx_mm_s, ROUND(f.vy_mm_s) AS vy_mm_s,
  ROUND(f.ball_x_mm) AS ball_x_mm, ROUND(f.ball_y_mm) AS ball_y_mm,
  ROUND(f.ball_vx_mm_s) AS ball_vx_mm_s, ROUND(f.ball_vy_mm_s) AS ball_vy_mm_s
FROM goals g
JOIN decisions d ON d.log = g.log AND d.robot_id = g.last_touch_robot_id
JOIN frames f ON f.log = g.log AND f.robot_id = g.last_touch_robot_id
WHERE g.own_goal AND g.last_touch_team = 'home' AND f.team = 'home'
  AND ABS(d.t_s - g.last_touch_t_s) < 0.001 AND ABS(f.t_s - g.last_touch_t_s) < 0.001
ORDER BY g.log, g.t_s
