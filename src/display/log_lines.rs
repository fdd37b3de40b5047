//! The log lines: game events, stuck detection and recovery, transitions.

use super::*;

impl Display {
    /// Log lines of this frame: game events, motion events, and the
    /// transitions that changed a robot's state or plan.
    pub(super) fn log_lines(&self, t: u64, f: &FrameMsgs) -> Vec<Log> {
        let line = |level: log::Level, name: String, message: String| Log {
            timestamp: Some(stamp(t)),
            level: level as i32,
            message,
            name,
            ..Log::default()
        };
        let mut lines = Vec::new();
        for e in &f.events {
            let kind = GameEventKind::try_from(e.kind).unwrap_or(GameEventKind::Unspecified);
            let mut text = kind.as_str_name().trim_start_matches("GAME_EVENT_KIND_").to_lowercase().replace('_', " ");
            let team = Team::try_from(e.team).unwrap_or(Team::Unspecified);
            if team != Team::Unspecified {
                text.push_str(&format!(" ({})", team.name()));
            }
            if let Some(s) = e.score {
                text.push_str(&format!(", score {}-{}", s.home, s.away));
            }
            if !e.detail.is_empty() && !text.starts_with(&e.detail) {
                text.push_str(&format!(": {}", e.detail));
            }
            lines.push(line(log::Level::Info, "referee".to_owned(), text));
        }
        for e in &f.motion {
            let kind = MotionEventKind::try_from(e.kind).unwrap_or(MotionEventKind::Unspecified);
            let at = e.position.map(|p| format!(" at ({:.0}, {:.0}) mm", p.x_mm, p.y_mm)).unwrap_or_default();
            let (level, text) = match kind {
                MotionEventKind::StuckDetected => (log::Level::Warning, format!("robot {} stuck ({}){at}", e.robot_id, e.cause)),
                MotionEventKind::RecoveryStarted => (log::Level::Info, format!("robot {} recovery started{at}", e.robot_id)),
                MotionEventKind::RecoveryEnded => (log::Level::Info, format!("robot {} recovery ended ({}){at}", e.robot_id, e.outcome().as_str_name().trim_start_matches("RECOVERY_OUTCOME_").to_lowercase())),
                MotionEventKind::Unspecified => continue,
            };
            lines.push(line(level, format!("motion/{}", e.robot_id), text));
        }
        for p in &f.players {
            if p.fired.is_empty() {
                continue;
            }
            let changed = self.labels.get(&p.robot_id).is_none_or(|(last, _)| last.next_state != p.next_state || last.plan != p.plan);
            if p.state != p.next_state || changed {
                lines.push(line(
                    log::Level::Info,
                    format!("strategy/{}", p.robot_id),
                    format!("robot {} {}: {} fired, {} -> {} (plan {})", p.robot_id, p.role, p.fired, p.state, p.next_state, p.plan),
                ));
            }
        }
        lines
    }
}
