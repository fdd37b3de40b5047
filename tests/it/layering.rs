//! The layers of the house, checked rather than agreed on: every `crate::`
//! path in a module's code (tests excluded) must lead to a module that its
//! layer may use.
//!
//! * The stages (vision, estimator, strategy, motion, radio) use only the
//!   runtime (`runtime`), the messages, the field, the shared geometry, the
//!   FIRA rules and the camera model: no log format, viewer, edge, command
//!   line, configuration, pipeline assembly, statistics, simulator, nor
//!   another stage.
//! * The runtime uses only the messages: it knows no file format, no stage
//!   and no configuration.
//! * The simulated world stands in for reality, so besides what a stage may
//!   use (the camera model among it) it shares reality's radio wire format
//!   (`radio::packet`). It plays an opponent, but the pipeline builds that
//!   one.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

const STAGES: [&str; 5] = ["vision", "estimator", "strategy", "motion", "radio"];
const SHARED: [&str; 6] = ["runtime", "msg", "field", "geom", "rules", "camera"];
const SIM_SHARES: [&str; 1] = ["radio::packet"];

/// Every `.rs` file under `dir`.
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The code of a file before its `#[cfg(test)]` module, without comments.
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap_or("");
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn ident(s: &str) -> &str {
    let end = s.find(|c: char| !(c.is_alphanumeric() || c == '_')).unwrap_or(s.len());
    &s[..end]
}

/// Every `crate::` path in `code`, as `module` or `module::item`; a brace
/// group after the module gives one path per item.
pub fn crate_paths(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (i, _) in code.match_indices("crate::") {
        let rest = &code[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            // `use crate::{a, b::c}`: each item's module and first item.
            let group = &group[..group.find('}').unwrap_or(group.len())];
            for item in group.split(',').map(str::trim).filter(|s| !s.is_empty()) {
                out.extend(crate_paths(&format!("crate::{item}")));
            }
            continue;
        }
        let module = ident(rest);
        if module.is_empty() {
            continue;
        }
        let after = &rest[module.len()..];
        match after.strip_prefix("::") {
            Some(tail) if tail.starts_with('{') => {
                let group = &tail[1..tail.find('}').unwrap_or(tail.len())];
                for item in group.split(',').map(str::trim).filter(|s| !s.is_empty()) {
                    out.insert(format!("{module}::{}", ident(item)));
                }
            }
            Some(tail) => {
                out.insert(format!("{module}::{}", ident(tail)));
            }
            None => {
                out.insert(module.to_owned());
            }
        }
    }
    out
}

/// What the module at `src/<module>` may not reach, as a reason, if anything.
fn forbidden(module: &str, path: &str) -> Option<String> {
    let target = path.split("::").next().unwrap_or(path);
    if target == module {
        return None;
    }
    if STAGES.contains(&module) {
        return (!SHARED.contains(&target)).then(|| format!("stage {module} may use only {SHARED:?}"));
    }
    if module == "runtime" {
        return (target != "msg").then(|| "the runtime may use only msg".to_owned());
    }
    if module == "sim" {
        let shared = SHARED.contains(&target) || SIM_SHARES.contains(&path);
        return (!shared).then(|| format!("the simulator may use only {SHARED:?} and {SIM_SHARES:?}"));
    }
    None
}

/// Every forbidden path in the crate at `root`: (file, path, why).
fn violations(root: &Path) -> Vec<(String, String, String)> {
    let mut files = Vec::new();
    sources(&root.join("src"), &mut files);
    let mut out = Vec::new();
    for f in files {
        let rel = f.strip_prefix(root.join("src")).unwrap().to_string_lossy().into_owned();
        let module = rel.split('/').next().unwrap_or("").trim_end_matches(".rs").to_owned();
        let text = std::fs::read_to_string(&f).unwrap();
        for path in crate_paths(&code(&text)) {
            if let Some(why) = forbidden(&module, &path) {
                out.push((rel.clone(), path, why));
            }
        }
    }
    out
}

#[test]
fn stages_use_only_the_runtime_and_shared_modules_and_the_runtime_knows_no_log() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let found = violations(root);
    assert!(found.is_empty(), "layering broken:\n{}", found.iter().map(|(f, p, w)| format!("  src/{f}: crate::{p} ({w})")).collect::<Vec<_>>().join("\n"));
}

#[test]
fn the_check_fails_when_a_forbidden_import_is_added() {
    // A copy of the tree with one forbidden line per layer.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    sources(&root.join("src"), &mut files);
    for f in &files {
        let to = dir.path().join(f.strip_prefix(root).unwrap());
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(f, &to).unwrap();
    }
    let append = |file: &str, line: &str| {
        let p = dir.path().join("src").join(file);
        let text = std::fs::read_to_string(&p).unwrap();
        std::fs::write(&p, format!("{line}\n{text}")).unwrap();
    };
    append("strategy/plan.rs", "use crate::motion::Motion;");
    append("runtime/replay.rs", "use crate::log::LoggedMsg;");
    append("vision/blobs.rs", "use crate::{viz, log};");
    append("sim/physics/mod.rs", "use crate::strategy::StrategyStage;");
    let found: BTreeSet<(String, String)> = violations(dir.path()).into_iter().map(|(f, p, _)| (f, p)).collect();
    for (file, path) in [
        ("strategy/plan.rs", "motion::Motion"),
        ("runtime/replay.rs", "log::LoggedMsg"),
        ("sim/physics/mod.rs", "strategy::StrategyStage"),
        ("vision/blobs.rs", "viz"),
        ("vision/blobs.rs", "log"),
    ] {
        assert!(found.contains(&(file.to_owned(), path.to_owned())), "{file} {path} not caught: {found:?}");
    }
    assert_eq!(found.len(), 5, "only the added lines break the layers: {found:?}");
}

#[test]
fn paths_are_read_from_uses_groups_and_inline_calls() {
    let p = crate_paths(&code("use crate::vision::{patches::Rect, geometry};\nlet x = crate::log::open(); // crate::viz::x\n#[cfg(test)]\nuse crate::cli;"));
    assert_eq!(p, ["log::open", "vision::geometry", "vision::patches"].into_iter().map(String::from).collect());
}
