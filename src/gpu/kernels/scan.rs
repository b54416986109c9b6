//! Reading WGSL as text: whole names, calls and definitions, the composer's checks that a
//! shader keeps to the rules of [`super`], and the renaming of whole names.

use crate::sim::scenario::SceneArray;

/// Whether `c` may continue a WGSL identifier.
fn identifier_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// Where `token` (a name and what follows it, such as `obs[`) starts in WGSL `source` as a
/// whole name: not the tail of a longer one (`xobs[`).
fn whole_name_at<'a>(source: &'a str, token: &'a str) -> impl Iterator<Item = usize> + 'a {
    source.match_indices(token).map(|(at, _)| at).filter(|&at| !source[..at].ends_with(identifier_char))
}

/// Whether WGSL `source` calls `function` (not only defines it).
pub(super) fn calls(source: &str, function: &str) -> bool {
    whole_name_at(source, &format!("{function}(")).any(|at| !source[..at].trim_end().ends_with("fn"))
}

/// Whether WGSL `source` defines a function named `function`.
pub(super) fn defines(source: &str, function: &str) -> bool {
    source.lines().any(|l| {
        l.trim_start()
            .strip_prefix("fn ")
            .is_some_and(|r| r.trim_start().strip_prefix(function).is_some_and(|r| r.trim_start().starts_with('(')))
    })
}

/// Whether WGSL `source` declares a `@compute` entry point.
pub(super) fn declares_compute(source: &str) -> bool {
    source.lines().any(|l| l.trim_start().starts_with("@compute"))
}

/// Whether WGSL `source` indexes the `obs` binding (`obs[`, not `xobs[`).
pub(super) fn indexes_obs(source: &str) -> bool {
    whole_name_at(source, "obs[").next().is_some()
}

/// The first scenario array that WGSL `source` indexes itself rather than through its
/// accessor.
pub(super) fn indexes_scene(source: &str) -> Option<SceneArray> {
    SceneArray::ALL.iter().copied().find(|a| whole_name_at(source, &format!("{}[", a.name())).next().is_some())
}

/// `wgsl` with every `name` that is not the head of a longer name (`params.rays`, not
/// `params.rays_x`) replaced by `with`.
pub(super) fn replace_whole(wgsl: &str, name: &str, with: &str) -> String {
    let mut replaced = String::with_capacity(wgsl.len());
    let mut rest = wgsl;
    while let Some(at) = rest.find(name) {
        let after = &rest[at + name.len()..];
        let whole = !after.starts_with(identifier_char);
        replaced.push_str(&rest[..at]);
        replaced.push_str(if whole { with } else { name });
        rest = after;
    }
    replaced.push_str(rest);
    replaced
}
