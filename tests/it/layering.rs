//! The layers of the house, checked rather than agreed on: every `crate::`
//! path in a module's code (tests excluded) must lead to a module that the
//! table [`LAYERS`] lets it use. The table names every top-level module of
//! `src/`, floor by floor, and may only point down: a module uses modules
//! of the floors below it, never its own floor's others (but for the
//! stages' shared ground) and never a floor above.
//!
//! * Ground: the field, the messages and their topics and channel names,
//!   the shared geometry, the FIRA rules (teams, the goal rule, kick-offs),
//!   the palette, the camera model, the runtime (the `Stage` trait and the
//!   runner, which know no file format, no stage, no configuration) and
//!   the log format.
//! * The stages (vision, estimator, strategy, motion, radio) and the
//!   simulated world, which stands in for reality and so shares reality's
//!   radio wire format (`radio::packet`), nothing else of a stage.
//! * The run configuration: every stage's typed settings.
//! * The pipeline assembly, the statistics and the Foxglove display.
//! * The Rerun view and the report, which draw the statistics, and the
//!   what-if forks, which play the pipeline and count the statistics.
//! * The edge (devices) and the command line, which may use everything.
//!
//! Cargo workspace crates would enforce this too, as rerun's do; the
//! project stays one crate because every split crate is one more build
//! unit on a two-core CI machine for the same check, and a table test
//! states the rule in one place and fails with the file and the path.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

const GROUND: [&str; 8] = ["field", "msg", "geom", "rules", "palette", "camera", "runtime", "log"];
const STAGE_USES: &[&str] = &["runtime", "msg", "field", "geom", "rules", "camera"];

/// What each top-level module may use, floor by floor: (module, modules it
/// may use, single paths it may use besides).
const LAYERS: &[(&str, &[&str], &[&str])] = &[
    // Ground floor.
    ("field", &[], &[]),
    ("msg", &[], &[]),
    ("geom", &[], &[]),
    ("rules", &["field", "msg"], &[]),
    ("palette", &["msg"], &[]),
    ("camera", &["field", "msg", "geom"], &[]),
    ("runtime", &["msg"], &[]),
    ("log", &["msg"], &[]),
    // The stages and the simulated world.
    ("vision", STAGE_USES, &[]),
    ("estimator", STAGE_USES, &[]),
    ("strategy", STAGE_USES, &[]),
    ("motion", STAGE_USES, &[]),
    ("radio", STAGE_USES, &[]),
    ("sim", STAGE_USES, &["radio::packet"]),
    // The run configuration.
    ("config", &["field", "msg", "geom", "rules", "vision", "estimator", "strategy", "motion", "radio", "sim"], &[]),
    // Assembly, statistics, display.
    ("pipeline", &["field", "msg", "geom", "rules", "camera", "runtime", "log", "vision", "estimator", "strategy", "motion", "radio", "sim", "config"], &[]),
    ("stats", &["field", "msg", "geom", "rules", "log", "config"], &[]),
    ("display", &["field", "msg", "geom", "rules", "palette", "camera"], &[]),
    // Pictures of the statistics.
    ("viz", &["field", "msg", "geom", "rules", "palette", "camera", "log", "stats"], &[]),
    ("report", &["field", "msg", "geom", "rules", "palette", "config", "stats"], &[]),
    // Closed-loop forks of a logged moment: the pipeline and the
    // statistics of each fork.
    ("whatif", &["field", "msg", "geom", "rules", "runtime", "log", "sim", "config", "pipeline", "stats"], &[]),
    // The edge and the command line.
    // The FIRASim sockets implement the simulated world's transport.
    ("edge", &["field", "msg", "camera", "radio", "runtime"], &["sim::firasim"]),
    ("cli", &["*"], &[]),
];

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
    let Some((_, uses, paths)) = LAYERS.iter().find(|(m, _, _)| *m == module) else {
        return Some(format!("module {module} has no row in the layering table"));
    };
    let allowed = uses.contains(&"*") || uses.contains(&target) || paths.contains(&path);
    (!allowed).then(|| format!("{module} may use only {uses:?}{}", if paths.is_empty() { String::new() } else { format!(" and {paths:?}") }))
}

/// The top-level modules of the crate at `root`: its `src/` entries.
fn modules(root: &Path) -> BTreeSet<String> {
    std::fs::read_dir(root.join("src"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir() || p.extension().is_some_and(|e| e == "rs"))
        .map(|p| p.file_name().unwrap().to_string_lossy().trim_end_matches(".rs").to_owned())
        .filter(|m| m != "lib" && m != "main")
        .collect()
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
fn every_module_uses_only_what_its_row_of_the_table_allows() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let found = violations(root);
    assert!(found.is_empty(), "layering broken:\n{}", found.iter().map(|(f, p, w)| format!("  src/{f}: crate::{p} ({w})")).collect::<Vec<_>>().join("\n"));
}

#[test]
fn the_table_names_every_module_once_and_points_only_down() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let rows: Vec<&str> = LAYERS.iter().map(|(m, _, _)| *m).collect();
    let named: BTreeSet<String> = rows.iter().map(|m| (*m).to_owned()).collect();
    assert_eq!(named.len(), rows.len(), "a module has two rows");
    assert_eq!(named, modules(root), "the table and src/ disagree");
    // Down only: a module's uses all have rows above it (the ground's
    // modules among each other too), so the table has no circle.
    for (i, (module, uses, paths)) in LAYERS.iter().enumerate() {
        for used in uses.iter().filter(|u| **u != "*").chain(paths.iter()) {
            let target = used.split("::").next().unwrap();
            let at = rows.iter().position(|m| *m == target).unwrap_or_else(|| panic!("{module} uses {used}, which has no row"));
            assert!(at < i, "{module} uses {used}, which is not below it");
        }
    }
    assert!(GROUND.iter().all(|g| rows.iter().position(|m| m == g) < rows.iter().position(|m| *m == "vision")));
}

#[test]
fn the_check_fails_when_a_forbidden_import_is_added_to_any_module() {
    // A copy of the tree with one forbidden line in every module but the
    // command line (which may use everything): the first module above it
    // in the table that it may not use.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    sources(&root.join("src"), &mut files);
    for f in &files {
        let to = dir.path().join(f.strip_prefix(root).unwrap());
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(f, &to).unwrap();
    }
    let mut expected = BTreeSet::new();
    for (module, uses, _) in LAYERS.iter().filter(|(_, u, _)| !u.contains(&"*")) {
        let Some((target, _, _)) = LAYERS.iter().find(|(m, _, _)| m != module && !uses.contains(m)) else { continue };
        let file = if dir.path().join("src").join(module).is_dir() { format!("{module}/mod.rs") } else { format!("{module}.rs") };
        let p = dir.path().join("src").join(&file);
        let text = std::fs::read_to_string(&p).unwrap();
        std::fs::write(&p, format!("use crate::{target}::Anything;\n{text}")).unwrap();
        expected.insert((file, format!("{target}::Anything")));
    }
    // The simulator may use the radio's wire format, not the radio stage.
    let p = dir.path().join("src/sim/receiver.rs");
    let text = std::fs::read_to_string(&p).unwrap();
    std::fs::write(&p, format!("use crate::radio::RadioEncoder;\n{text}")).unwrap();
    expected.insert(("sim/receiver.rs".to_owned(), "radio::RadioEncoder".to_owned()));
    let found: BTreeSet<(String, String)> = violations(dir.path()).into_iter().map(|(f, p, _)| (f, p)).collect();
    assert_eq!(found, expected, "exactly the added lines break the layers");
    assert_eq!(expected.len(), LAYERS.len(), "one per module but cli, and one for the simulator's exception");
}

#[test]
fn paths_are_read_from_uses_groups_and_inline_calls() {
    let p = crate_paths(&code("use crate::vision::{patches::Rect, geometry};\nlet x = crate::log::open(); // crate::viz::x\n#[cfg(test)]\nuse crate::cli;"));
    assert_eq!(p, ["log::open", "vision::geometry", "vision::patches"].into_iter().map(String::from).collect());
}
