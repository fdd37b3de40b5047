//! The previous metadata layout, read into a [`RunConfig`].
//!
//! Before the run configuration, a log's `mi20` metadata held the
//! implementation of each slot as a JSON map (`pipeline`), the settings as
//! untyped JSON (`config`) with the strategy as a name or a path, and the
//! frame period on its own (`frame_period_ns`, or `fps` for imports). Such
//! a log names its strategy but does not hold its text, so the strategy is
//! resolved now, from today's built-ins or the file at that path, and its
//! origin says so. The world is kept verbatim: a replay never rebuilds it.

use std::collections::BTreeMap;

use serde_json::Value;

use super::{
    ConfigError, EstimatorSetup, Implementation, MotionSetup, RadioSetup, RunConfig, StrategySetup, StrategySource, TextFile, Timing,
    VisionSetup, WorldSetup, RUN_CONFIG_VERSION,
};
use crate::estimator::EstimatorConfig;
use crate::motion::MotionConfig;

/// The strategy a log of this layout ran under `name`. Until mi20's own
/// `one-three-rotational` replaced it, that name was the thesis's team,
/// which ships today as `one-three-thesis`: its text under its old name.
fn resolve_named(name: &str) -> Result<StrategySource, ConfigError> {
    if name != "one-three-rotational" {
        return StrategySource::resolve(name);
    }
    let thesis = StrategySource::builtin("one-three-thesis").toml;
    let text = thesis.replacen("\nname = \"one-three-thesis\"\n", "\nname = \"one-three-rotational\"\n", 1);
    StrategySource::from_text("builtin:one-three-rotational (the thesis's team, today's one-three-thesis)", &text)
}

/// The physics world an earlier layout describes, as this build sets one
/// up: its camera, half and JPEG quality, and the away strategy it names
/// (resolved by name, as the log holds no text). `None` for another world.
pub fn physics_of(name: &str, config: &Value) -> Option<(crate::sim::physics::PhysicsConfig, StrategySource)> {
    if name != "physics" {
        return None;
    }
    let away = resolve_named(config.get("away")?.as_str()?).ok()?;
    let camera = config.get("camera").and_then(|c| serde_json::from_value(c.clone()).ok());
    let mut physics = crate::sim::physics::PhysicsConfig { camera, ..Default::default() };
    if let Some(h) = config.get("half_s").and_then(Value::as_f64) {
        physics.half_s = h;
    }
    if let Some(q) = config.get("jpeg_quality").and_then(Value::as_i64) {
        physics.jpeg_quality = i32::try_from(q).unwrap_or(physics.jpeg_quality);
    }
    Some((physics, away))
}

/// Read the previous layout's metadata entries.
pub fn from_metadata(origin: &str, meta: &BTreeMap<String, String>) -> Result<RunConfig, ConfigError> {
    let invalid = |reason: String| ConfigError::Invalid { origin: origin.to_owned(), reason };
    let Some(pipeline) = meta.get("pipeline") else {
        return Err(invalid(format!(
            "has neither mi20.{} nor mi20.pipeline metadata, so the recorded implementations are unknown",
            super::METADATA_KEY
        )));
    };
    let pipeline: BTreeMap<String, String> = serde_json::from_str(pipeline)
        .map_err(|e| invalid(format!("metadata entry mi20.pipeline is not a JSON map of slot to implementation: {e}")))?;
    let config: Value = match meta.get("config") {
        Some(text) => serde_json::from_str(text).map_err(|e| invalid(format!("metadata entry mi20.config is not JSON: {e}")))?,
        None => Value::Object(Default::default()),
    };
    let section = |key: &str| config.get(key).cloned().filter(|v| !v.is_null());
    // A settings table, absent meaning every default.
    let typed = |key: &str| match section(key) {
        None => Ok(Value::Object(Default::default())),
        Some(v) if v.is_object() => Ok(v),
        Some(_) => Err(invalid(format!("mi20.config {key} is not a JSON object"))),
    };

    let estimator: EstimatorConfig = serde_json::from_value(typed("estimator")?)
        .map_err(|e| invalid(format!("mi20.config estimator: {e}")))?;
    let mut motion: MotionConfig =
        serde_json::from_value(typed("motion")?).map_err(|e| invalid(format!("mi20.config motion: {e}")))?;
    // This layout predates the stuck detector's robot model.
    motion.stuck.expectation = crate::motion::stuck::Expectation::Command;
    let home = config.pointer("/strategy/home").and_then(Value::as_str).ok_or_else(|| {
        invalid("mi20.config has no strategy.home, so the strategy that ran is unknown".to_owned())
    })?;
    let mut home = resolve_named(home).map_err(|e| invalid(format!("the strategy named in mi20.config strategy.home: {e}")))?;
    home.origin = format!("{} (resolved when this log was read: the log names it but does not hold its text)", home.origin);

    let frame_period_ns = match (meta.get("frame_period_ns"), meta.get("fps"), config.get("camera_fps").and_then(Value::as_f64)) {
        (Some(ns), _, _) => ns.parse::<u64>().map_err(|e| invalid(format!("mi20.frame_period_ns {ns:?}: {e}")))?,
        (None, Some(fps), _) => {
            let fps: f64 = fps.parse().map_err(|e| invalid(format!("mi20.fps {fps:?}: {e}")))?;
            Timing::at_fps(fps, 0.0).frame_period_ns
        }
        (None, None, Some(fps)) => Timing::at_fps(fps, 0.0).frame_period_ns,
        (None, None, None) => Timing::default().frame_period_ns,
    };
    let world_json = section("world");
    // The previous layout gave the world and the estimator their own dead
    // times; the pipeline's is the estimator's.
    let timing = Timing { frame_period_ns, dead_time_ms: estimator.dead_time_ms };
    let world = match pipeline.get("world") {
        Some(name) => WorldSetup::Legacy { name: name.clone(), config: world_json.unwrap_or(Value::Null) },
        None => WorldSetup::Camera { source: meta.get("camera").or(meta.get("source")).cloned().unwrap_or_default(), h264: None },
    };
    let calibration = config
        .pointer("/vision/calibration_toml")
        .and_then(Value::as_str)
        .map(|text| TextFile { origin: "the vision calibration stored in the log".to_owned(), text: text.to_owned() });
    let seed = meta.get("seed").and_then(|s| s.parse().ok()).unwrap_or(0);
    // Not finished: the previous build fixed the stuck window (and gave the
    // world its own dead time), so the settings stay as they ran.
    Ok(RunConfig {
        version: RUN_CONFIG_VERSION,
        seed,
        timing,
        world,
        vision: VisionSetup { implementation: kind_of(&pipeline, "vision").map_err(&invalid)?, calibration },
        estimator: EstimatorSetup::new(kind_of(&pipeline, "estimator").map_err(&invalid)?, estimator),
        strategy: StrategySetup { implementation: kind_of(&pipeline, "strategy").map_err(&invalid)?, home },
        motion: MotionSetup { implementation: kind_of(&pipeline, "motion").map_err(&invalid)?, config: motion },
        radio: RadioSetup { implementation: kind_of(&pipeline, "radio").map_err(&invalid)? },
        // The previous layout ran on these, fixed in the code.
        field: crate::field::FieldGeometry::MIROSOT,
        stats: crate::config::Thresholds::default(),
    })
}

/// The implementation the previous layout's `pipeline` map names for
/// `slot`, mi20's default when it names none.
fn kind_of<K: Implementation>(pipeline: &BTreeMap<String, String>, slot: &str) -> Result<K, String> {
    match pipeline.get(slot) {
        None => Ok(K::ALL[0]),
        Some(name) => K::named(name).ok_or_else(|| format!("mi20.pipeline {slot}: {name:?} is none of {}", K::names())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta(pairs: &[(&str, &str)]) -> BTreeMap<String, String> {
        pairs.iter().map(|(k, v)| ((*k).to_owned(), (*v).to_owned())).collect()
    }

    #[test]
    fn a_record_log_of_the_previous_layout_reads_as_what_ran() {
        let m = meta(&[
            ("pipeline", r#"{"estimator":"kalman","motion":"thesis","radio":"packet","strategy":"fsm","vision":"pixels","world":"physics"}"#),
            ("config", r#"{"camera_fps":33.333333333333336,"estimator":{},"strategy":{"home":"two-two-wings"},"world":{"seed":7,"home":"two-two-wings","away":"ball-chaser","dead_time_ms":99.0,"camera":{"width_px":640,"height_px":480}}}"#),
            ("frame_period_ns", "30000000"),
            ("seed", "7"),
        ]);
        let c = from_metadata("old.mcap", &m).unwrap();
        assert_eq!(c.estimator.kind(), crate::config::EstimatorKind::Kalman);
        assert_eq!(c.strategy.home.name, "two-two-wings");
        assert!(c.strategy.home.origin.starts_with("builtin:two-two-wings (resolved"), "{}", c.strategy.home.origin);
        assert_eq!((c.timing.frame_period_ns, c.timing.dead_time_ms, c.seed), (30_000_000, 99.0, 7));
        assert_eq!(c.motion.config.stuck.dead_time_frames, 3);
        assert_eq!(c.motion.config.stuck.expectation, crate::motion::stuck::Expectation::Command);
        assert_eq!(c.world.name(), "physics");
        assert_eq!(c.world.camera().map(|cam| cam.width_px), Some(640));
    }

    #[test]
    fn an_import_of_the_previous_layout_takes_its_rate_and_calibration() {
        let m = meta(&[
            ("pipeline", r#"{"estimator":"smith","motion":"thesis","radio":"packet","strategy":"fsm","vision":"pixels"}"#),
            ("config", r#"{"strategy":{"home":"one-three-rotational"},"vision":{"calibration_toml":"our_colour = \"blue\"\n"}}"#),
            ("fps", "25"),
            ("source", "match.mp4"),
        ]);
        let c = from_metadata("import.mcap", &m).unwrap();
        assert_eq!(c.timing.frame_period_ns, 40_000_000);
        assert_eq!(c.world, WorldSetup::Camera { source: "match.mp4".to_owned(), h264: None });
        assert_eq!(c.vision.calibration.map(|f| f.text), Some("our_colour = \"blue\"\n".to_owned()));
        // The name meant the thesis's team when this layout was written.
        let thesis = StrategySource::builtin("one-three-thesis").toml;
        assert_eq!(c.strategy.home.name, "one-three-rotational");
        assert_eq!(c.strategy.home.toml.replacen("name = \"one-three-rotational\"", "name = \"one-three-thesis\"", 1), thesis);
        assert_ne!(c.strategy.home.content_hash, StrategySource::builtin("one-three-rotational").content_hash);
    }

    #[test]
    fn missing_or_broken_entries_are_named() {
        let e = from_metadata("x.mcap", &meta(&[])).unwrap_err().to_string();
        assert!(e.starts_with("x.mcap:") && e.contains("mi20.pipeline"), "{e}");
        let e = from_metadata("x.mcap", &meta(&[("pipeline", "[1]")])).unwrap_err().to_string();
        assert!(e.contains("mi20.pipeline is not a JSON map"), "{e}");
        let e = from_metadata("x.mcap", &meta(&[("pipeline", "{}"), ("config", "{}")])).unwrap_err().to_string();
        assert!(e.contains("strategy.home"), "{e}");
        let e = from_metadata("x.mcap", &meta(&[("pipeline", "{}"), ("config", r#"{"strategy":{"home":"gone.toml"}}"#)]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("gone.toml") && e.contains("cannot read"), "{e}");
    }
}
