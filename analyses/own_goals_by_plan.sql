-- Own goals: what our robot that put the ball into our own net was doing
-- (its role and plan) at its last touch. A goal's last touch is the robot
-- nearest the ball, within contact, in the last frame before the goal (own
-- goals in the top-level README). The decisions of that frame name the plan.
SELECT d.role, d.plan, COUNT(*) AS own_goals
FROM goals g
JOIN decisions d ON d.log = g.log AND d.robot_id = g.last_touch_robot_id
WHERE g.own_goal AND g.last_touch_team = 'home' AND ABS(d.t_s - g.last_touch_t_s) < 0.001
GROUP BY d.role, d.plan
ORDER BY own_goals DESC, d.role, d.plan
