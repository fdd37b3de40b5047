-- Where our robots get stuck: field third along x, and whether at a wall.
SELECT CASE WHEN x_mm < -366.7 THEN 'defence' WHEN x_mm < 366.7 THEN 'midfield' ELSE 'attack' END AS zone,
       CASE WHEN ABS(y_mm) > 800 OR ABS(x_mm) > 1000 THEN 'at a wall' ELSE 'open field' END AS place,
       COUNT(*) AS stuck_events
FROM stuck
WHERE kind = 'STUCK_DETECTED'
GROUP BY zone, place
ORDER BY zone, place
