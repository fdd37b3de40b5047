-- The shards of a tournament in DuckDB, without mi20: one row per match.
--   duckdb -c ".read docs/tournament-shards.sql"
-- (set the folder in the read_parquet pattern below).
SELECT
    count(*)                                              AS matches,
    avg(home_goals::INT - away_goals::INT)                AS goal_difference,
    avg((home_goals > away_goals)::INT)                   AS home_win_share,
    avg(home_shot_attempts_per_second)                    AS home_attempts_per_s,
    avg(away_shot_attempts_per_second)                    AS away_attempts_per_s,
    avg(home_recovery_after_failed_shot_s)                AS home_recovery_s,  -- nulls skipped
    avg(away_recovery_after_failed_shot_s)                AS away_recovery_s,
    avg(home_penalty_area_three_or_more_share)            AS home_three_in_area,
    avg(away_penalty_area_three_or_more_share)            AS away_three_in_area,
    sum(home_long_dribbles_conceded_ending_in_shot)       AS home_dribbles_conceded_to_shots,
    sum(away_long_dribbles_conceded_ending_in_shot)       AS away_dribbles_conceded_to_shots
FROM read_parquet('/shared/mi20/wings-vs-rotational/*.parquet')
GROUP BY home_strategy, away_strategy;
