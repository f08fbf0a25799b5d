//! Presets: named sets of scheme settings that trade speed for accuracy (`preset = "fast" |
//! "balanced" | "accurate"` at the top of a case). A preset fills only the keys the case
//! (with its --set overrides) leaves out, so any key given explicitly wins. The choice of
//! each preset's settings, with its measured cost and error, is in docs/tradeoff.md
//! (scripts/studies/tradeoff).

use serde::Deserialize;

use super::{apply_set, Case};
use crate::error::CaseError;

choice! {
    /// `preset`: a named set of scheme settings (`PRESETS`).
    pub enum Preset {
        Fast = "fast",
        Balanced = "balanced",
        Accurate = "accurate",
    }
}

/// The presets: (preset, (dotted key, TOML value) pairs). Chosen from the runs of
/// scripts/studies/tradeoff (docs/tradeoff.md): a looser CG tolerance and f64 sums cut the wall time
/// by 18-44% each at errors within the run-to-run spread; a tighter tolerance buys
/// nothing measurable by itself; particle shifting is the one scheme option that moves a
/// rising bubble's error beyond the spread.
pub const PRESETS: [(Preset, &[(&str, &str)]); 3] = [
    (
        Preset::Fast,
        &[
            ("pressure.tolerance", "1e-5"),
            ("pressure.reproducible", "false"),
        ],
    ),
    (
        Preset::Balanced,
        &[
            ("pressure.tolerance", "1e-8"),
            ("pressure.reproducible", "true"),
        ],
    ),
    (
        Preset::Accurate,
        &[
            ("pressure.tolerance", "1e-10"),
            ("pressure.reproducible", "true"),
            ("shifting.model", "\"lind\""),
        ],
    ),
];

/// The settings of `preset`.
pub fn settings(preset: Preset) -> &'static [(&'static str, &'static str)] {
    PRESETS
        .iter()
        .find(|(p, _)| *p == preset)
        .map(|(_, s)| *s)
        .unwrap_or_default()
}

/// Whether the dotted `path` is present in `root` (list elements by index).
fn has_path(root: &toml::Value, path: &str) -> bool {
    let mut cur = root;
    for part in path.split('.') {
        let next = match cur {
            toml::Value::Table(t) => t.get(part),
            toml::Value::Array(a) => part.parse::<usize>().ok().and_then(|i| a.get(i)),
            _ => None,
        };
        match next {
            Some(v) => cur = v,
            None => return false,
        }
    }
    true
}

/// The value in effect of each key of the case's preset, and whether it is the preset's
/// (false: the case sets its own).
pub fn effective(case: &Case) -> Vec<(String, String, bool)> {
    let Some(preset) = case.preset else {
        return Vec::new();
    };
    let list = settings(preset);
    let root = case
        .to_toml()
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .map(toml::Value::Table);
    list.iter()
        .map(|(key, value)| {
            let mut cur = root.as_ref();
            for part in key.split('.') {
                cur = cur.and_then(|v| v.get(part));
            }
            let want = format!("v = {value}")
                .parse::<toml::Table>()
                .ok()
                .and_then(|mut t| t.remove("v"));
            let now = match cur {
                Some(toml::Value::Float(f)) => format!("{f:e}"),
                Some(v) => v.to_string(),
                None => String::new(),
            };
            (key.to_string(), now, cur.is_some() && cur == want.as_ref())
        })
        .collect()
}

/// Fills the keys of the case's preset (if any) that `root` does not have.
pub fn apply(root: &mut toml::Value) -> Result<(), CaseError> {
    let value = match root.get("preset") {
        None => return Ok(()),
        Some(v @ toml::Value::String(_)) => v,
        Some(other) => {
            return Err(CaseError::Invalid {
                key: "preset".into(),
                msg: format!(
                    "must be a string (\"fast\", \"balanced\" or \"accurate\"), got {other}"
                ),
            })
        }
    };
    // The error of a lone value names no key: this one is `preset`.
    let preset = Preset::deserialize(value.clone()).map_err(|e| CaseError::Invalid {
        key: "preset".into(),
        msg: e.to_string().trim_end().to_string(),
    })?;
    for (key, value) in settings(preset) {
        if !has_path(root, key) {
            apply_set(root, &format!("{key}={value}"))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root(text: &str) -> toml::Value {
        toml::Value::Table(text.parse::<toml::Table>().unwrap_or_default())
    }

    #[test]
    fn a_preset_fills_only_the_missing_keys() {
        let mut r = root("preset = \"fast\"\n[pressure]\ntolerance = 1e-7\n");
        apply(&mut r).unwrap();
        let p = &r["pressure"];
        assert_eq!(
            p["tolerance"].as_float(),
            Some(1e-7),
            "an explicit key was overridden"
        );
        assert_eq!(p["reproducible"].as_bool(), Some(false));
        let mut r = root("[pressure]\ngamma = 0.01\n");
        apply(&mut r).unwrap();
        assert!(
            r["pressure"].get("tolerance").is_none(),
            "no preset, no change"
        );
    }

    #[test]
    fn an_unknown_preset_lists_the_choices() {
        let mut r = root("preset = \"quick\"\n");
        let e = apply(&mut r).unwrap_err().to_string();
        assert!(
            e.contains(
                "`preset` unknown variant `quick`, expected one of `fast`, `balanced`, `accurate`"
            ),
            "{e}"
        );
        let mut r = root("preset = 3\n");
        assert!(apply(&mut r)
            .unwrap_err()
            .to_string()
            .contains("must be a string"));
    }

    /// Every preset loads on a case that leaves its keys out (hysing_2d sets no pressure
    /// key), and each of its settings is then in effect.
    #[test]
    fn every_preset_takes_effect_on_a_case_without_those_keys() {
        let base = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/hysing_2d.toml"),
        )
        .unwrap_or_default();
        for (name, list) in PRESETS {
            let text = format!("preset = \"{name}\"\n{base}");
            let c = crate::config::Case::from_str_with(&text, &[]);
            assert!(c.is_ok(), "preset {name}: {:?}", c.err());
            if let Ok(c) = c {
                let eff = effective(&c);
                assert_eq!(eff.len(), list.len());
                for (key, value, from_preset) in eff {
                    assert!(
                        from_preset,
                        "preset {name}: {key} = {value} is not the preset's"
                    );
                }
            }
        }
    }
}
