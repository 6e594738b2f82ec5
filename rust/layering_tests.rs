//! No module cycle: the modules of the crate, read from their source, form no loop of
//! dependencies between siblings — neither between the top-level modules (`crate::x`
//! paths) nor between the submodules of one module (`super::x` paths, and names the parent
//! re-exports from a submodule). Test code (`#[cfg(test)]` modules and files) is left out:
//! a test may reach anywhere. A cycle fails with the loop and the lines that make it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// A module's path below the crate root (`[]` is `lib.rs`).
type ModPath = Vec<String>;

/// One source file: its path below `rust/`, its module path and its text.
struct Source {
    file: String,
    module: ModPath,
    text: String,
}

/// The module path of a file below `rust/` (`x/mod.rs` and `x.rs` are both `[x]`).
fn module_of(rel: &Path) -> ModPath {
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().unwrap_or_default();
    let stem = last.trim_end_matches(".rs").to_string();
    if stem != "mod" && stem != "lib" {
        parts.push(stem);
    }
    parts
}

/// A `mod name;` declaration of a file: its name, its `#[path = "…"]` if any, and
/// whether it is test code.
struct ModDecl {
    name: String,
    path: Option<String>,
    test: bool,
}

/// `text` without `//` comments (doc links are not dependencies) and without its
/// `#[cfg(test)]` items (an inline `mod tests { … }` block), and the `mod x;`
/// declarations it makes.
fn strip(text: &str) -> (String, Vec<ModDecl>) {
    let lines: Vec<&str> = text
        .lines()
        .map(|l| match l.find("//") {
            Some(k) => &l[..k],
            None => l,
        })
        .collect();
    let mut out = String::new();
    let mut decls = Vec::new();
    let mut k = 0;
    while k < lines.len() {
        // the attributes of an item, then the item
        let mut j = k;
        let (mut test, mut path) = (false, None);
        while j < lines.len() && lines[j].trim_start().starts_with("#[") {
            let attr = lines[j].trim();
            test |= attr == "#[cfg(test)]" || attr.starts_with("#[cfg(all(test");
            if let Some(p) = attr.strip_prefix("#[path = \"") {
                path = Some(p.trim_end_matches("\"]").to_string());
            }
            j += 1;
        }
        let item = lines.get(j).map(|l| l.trim()).unwrap_or("");
        let decl = item
            .trim_start_matches("pub(crate) ")
            .trim_start_matches("pub(super) ")
            .trim_start_matches("pub ");
        if let Some(rest) = decl.strip_prefix("mod ") {
            let name = rest
                .trim_end_matches(';')
                .trim_end_matches('{')
                .trim()
                .to_string();
            if rest.trim_end().ends_with(';') {
                decls.push(ModDecl { name, path, test });
            } else if test {
                // an inline test block: skip to its matching brace
                let mut depth = 0i32;
                loop {
                    depth += lines[j].matches('{').count() as i32;
                    depth -= lines[j].matches('}').count() as i32;
                    j += 1;
                    if depth <= 0 || j >= lines.len() {
                        break;
                    }
                }
                k = j;
                continue;
            }
        }
        out.push_str(lines[k]);
        out.push('\n');
        k += 1;
    }
    (out, decls)
}

/// The first path segments after each `prefix` (`crate::`, `super::`) in `text`, with
/// the grouped form `prefix{a::X, b}` read as `a` and `b`, and the line of each.
fn segments_after(text: &str, prefix: &str) -> Vec<(String, usize)> {
    let mut found = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(k) = rest.find(prefix) {
            let before = rest[..k].chars().last();
            rest = &rest[k + prefix.len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue; // part of a longer path (`a::super::`) or a name
            }
            let group = rest.strip_prefix('{');
            let items: Vec<&str> = match group {
                Some(g) => g.split('}').next().unwrap_or("").split(',').collect(),
                None => vec![rest],
            };
            for item in items {
                let name: String = item
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() {
                    found.push((name, n + 1));
                }
            }
        }
    }
    found
}

/// `pub use m::…` / `pub(crate) use m::{…}` lines of a module: the submodule each name it
/// re-exports comes from.
fn re_exports(text: &str) -> BTreeMap<String, String> {
    let mut map = BTreeMap::new();
    let joined = text.replace('\n', " ");
    for part in joined.split(';') {
        let t = part.trim();
        let t = t
            .strip_prefix("pub use ")
            .or_else(|| t.strip_prefix("pub(crate) use "))
            .or_else(|| t.strip_prefix("pub(super) use "));
        let Some(t) = t else { continue };
        let Some((module, names)) = t.split_once("::") else {
            continue;
        };
        let names = names.trim().trim_start_matches('{').trim_end_matches('}');
        for name in names.split(',') {
            let last = name.trim().rsplit("::").next().unwrap_or("").trim();
            let last = last.rsplit(" as ").next().unwrap_or(last).trim();
            if !last.is_empty() {
                map.insert(last.to_string(), module.trim().to_string());
            }
        }
    }
    map
}

/// A dependency between two sibling modules and the line that makes it.
type Edges = BTreeMap<(ModPath, ModPath), String>;

/// The dependencies between sibling modules of `sources`.
fn sibling_edges(sources: &[Source]) -> Edges {
    // `#[path = "f.rs"] mod name;` puts a file (beside the declaring one) at another path
    let mut moved: BTreeMap<String, ModPath> = BTreeMap::new();
    let mut tests: BTreeSet<ModPath> = BTreeSet::new();
    let mut stripped = Vec::new();
    for s in sources {
        let (text, decls) = strip(&s.text);
        for d in decls {
            let mut m = s.module.clone();
            m.push(d.name);
            if let Some(p) = d.path {
                let dir = s
                    .file
                    .rsplit_once('/')
                    .map(|(d, _)| format!("{d}/"))
                    .unwrap_or_default();
                moved.insert(format!("{dir}{p}"), m.clone());
            }
            if d.test {
                tests.insert(m);
            }
        }
        stripped.push((s, text));
    }
    let mut texts: BTreeMap<ModPath, String> = BTreeMap::new();
    let mut files: BTreeMap<ModPath, &str> = BTreeMap::new();
    for (s, text) in stripped {
        let module = moved
            .get(&s.file)
            .cloned()
            .unwrap_or_else(|| s.module.clone());
        files.insert(module.clone(), &s.file);
        texts.insert(module, text);
    }
    let is_test = |m: &ModPath| (1..=m.len()).any(|k| tests.contains(&m[..k]));
    let children = |parent: &ModPath| -> BTreeSet<String> {
        texts
            .keys()
            .filter(|m| m.len() == parent.len() + 1 && m[..parent.len()] == parent[..])
            .filter(|m| !is_test(m))
            .map(|m| m[parent.len()].clone())
            .collect()
    };
    let mut edges = Edges::new();
    for (module, text) in &texts {
        if module.is_empty() || is_test(module) {
            continue;
        }
        // (the parent whose children are the siblings, the prefix that names them)
        let mut scopes = vec![(Vec::new(), "crate::")];
        if module.len() >= 2 {
            scopes.push((module[..module.len() - 1].to_vec(), "super::"));
        }
        for (parent, prefix) in scopes {
            let siblings = children(&parent);
            let exports = re_exports(texts.get(&parent).map(String::as_str).unwrap_or(""));
            let here = module[parent.len()].clone();
            for (name, line) in segments_after(text, prefix) {
                let target = if siblings.contains(&name) {
                    name.clone()
                } else if let Some(m) = exports.get(&name).filter(|m| siblings.contains(*m)) {
                    m.clone()
                } else {
                    continue;
                };
                if target == here {
                    continue;
                }
                let mut a = parent.clone();
                a.push(here.clone());
                let mut b = parent.clone();
                b.push(target);
                let file = files[module];
                edges
                    .entry((a, b))
                    .or_insert_with(|| format!("{file}:{line} ({prefix}{name})"));
            }
        }
    }
    edges
}

/// The loops of `edges`: each strongly connected group of more than one module, sorted.
fn cycles(edges: &Edges) -> Vec<Vec<ModPath>> {
    let mut adj: BTreeMap<&ModPath, Vec<&ModPath>> = BTreeMap::new();
    for (a, b) in edges.keys() {
        adj.entry(a).or_default().push(b);
        adj.entry(b).or_default();
    }
    // reachability is enough for a few dozen modules: a ~ b when each reaches the other
    let reach = |from: &ModPath| -> BTreeSet<ModPath> {
        let mut seen = BTreeSet::new();
        let mut stack = vec![from];
        while let Some(m) = stack.pop() {
            for &n in &adj[m] {
                if seen.insert(n.clone()) {
                    stack.push(n);
                }
            }
        }
        seen
    };
    let reaches: BTreeMap<&ModPath, BTreeSet<ModPath>> =
        adj.keys().map(|&m| (m, reach(m))).collect();
    let mut groups: BTreeSet<Vec<ModPath>> = BTreeSet::new();
    for (&m, r) in &reaches {
        if !r.contains(m) {
            continue;
        }
        let group: Vec<ModPath> = r
            .iter()
            .filter(|n| reaches[n].contains(m))
            .cloned()
            .collect();
        groups.insert(group);
    }
    groups.into_iter().collect()
}

fn describe(edges: &Edges, group: &[ModPath]) -> String {
    let set: BTreeSet<&ModPath> = group.iter().collect();
    let mut lines = vec![format!(
        "cycle between {}:",
        group
            .iter()
            .map(|m| m.join("::"))
            .collect::<Vec<_>>()
            .join(", ")
    )];
    for ((a, b), at) in edges {
        if set.contains(a) && set.contains(b) {
            lines.push(format!("  {} -> {}  at {at}", a.join("::"), b.join("::")));
        }
    }
    lines.join("\n")
}

fn read_tree(dir: &Path, root: &Path, out: &mut Vec<Source>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            read_tree(&path, root, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let rel = path.strip_prefix(root).unwrap();
            out.push(Source {
                file: rel.to_string_lossy().replace('\\', "/"),
                module: module_of(rel),
                text: std::fs::read_to_string(&path).unwrap(),
            });
        }
    }
}

fn crate_sources() -> Vec<Source> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("rust");
    let mut out = Vec::new();
    read_tree(&root, &root, &mut out);
    out
}

/// Dependencies left out of the check because they close a cycle that is not yet
/// removed; each must still exist (else the test says to delete its entry).
const KNOWN_CYCLE_EDGES: &[(&str, &str)] = &[
    // disturbance: `PulseStream` and `GustStream` live in `schedule`, which builds its
    // streams from `pulse::ForcePulse` and `wind::WindConfig`. Removed when the
    // disturbance rework moves the two stream types beside the pulses and gusts.
    ("disturbance::pulse", "disturbance::schedule"),
    ("disturbance::wind", "disturbance::schedule"),
];

#[test]
fn the_crate_has_no_module_cycle() {
    let sources = crate_sources();
    assert!(sources.len() > 40, "read {} files", sources.len());
    let mut edges = sibling_edges(&sources);
    let p = |s: &str| s.split("::").map(String::from).collect::<ModPath>();
    for (a, b) in KNOWN_CYCLE_EDGES {
        assert!(
            edges.remove(&(p(a), p(b))).is_some(),
            "{a} no longer uses {b}: delete its entry from KNOWN_CYCLE_EDGES"
        );
    }
    let found = cycles(&edges);
    let text: Vec<String> = found.iter().map(|g| describe(&edges, g)).collect();
    assert!(found.is_empty(), "module cycles:\n{}", text.join("\n"));
    // the reader sees the dependencies that are there
    let has = |a: &str, b: &str| edges.contains_key(&(p(a), p(b)));
    assert!(has("config", "aero"), "crate::aero in config.rs");
    assert!(
        has("kinematics::schedule", "kinematics::abdomen"),
        "super::abdomen"
    );
    assert!(
        has("kinematics::abdomen", "kinematics::laws"),
        "super::laws"
    );
    assert!(has("python::guard", "python::errors"), "super::errors");
}

fn src(path: &str, text: &str) -> Source {
    Source {
        file: path.to_string(),
        module: module_of(Path::new(path)),
        text: text.to_string(),
    }
}

#[test]
fn a_planted_cycle_is_found() {
    let tree = |planted: &str| {
        vec![
            src("lib.rs", "pub mod a;\npub mod b;\npub mod c;\n"),
            src("a/mod.rs", "mod x;\nmod y;\npub use y::Thing;\n"),
            src("a/x.rs", "use super::Thing;\nuse crate::b::B;\n"),
            src("a/y.rs", &format!("pub struct Thing;\n{planted}\n")),
            src(
                "b.rs",
                "/// [`crate::c`] is only a doc link\npub struct B;\n",
            ),
            src(
                "c.rs",
                "use crate::{a::X, b::B};\n#[cfg(test)]\nmod tests {\n    use crate::c;\n}\n",
            ),
        ]
    };
    let clean = sibling_edges(&tree(""));
    assert!(cycles(&clean).is_empty(), "{clean:?}");
    // a re-exported name counts as its submodule; a grouped `use` counts every member
    let p = |s: &str| s.split("::").map(String::from).collect::<ModPath>();
    assert!(clean.contains_key(&(p("a::x"), p("a::y"))));
    assert!(clean.contains_key(&(p("c"), p("a"))) && clean.contains_key(&(p("c"), p("b"))));
    assert!(
        !clean.contains_key(&(p("b"), p("c"))),
        "doc links are no dependency"
    );

    let sub = sibling_edges(&tree("use super::x::helper;"));
    assert_eq!(cycles(&sub), vec![vec![p("a::x"), p("a::y")]]);
    let top = sibling_edges(&tree("fn f() { crate::c::g() }"));
    let found = cycles(&top);
    assert_eq!(found, vec![vec![p("a"), p("c")]]);
    assert!(describe(&top, &found[0]).contains("a/y.rs:2 (crate::c)"));
}
