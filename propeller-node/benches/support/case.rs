//! The coupled X-HALE case's settings, for the benches that stand for its propeller step.

/// `nodes.propeller.config.KEY` (a number) of `cases/xhale-coupled.toml`.
pub fn setting(key: &str) -> f64 {
    let case: toml::Value = toml::from_str(include_str!("../../../cases/xhale-coupled.toml"))
        .expect("xhale-coupled.toml");
    case["nodes"]["propeller"]["config"][key]
        .as_float()
        .unwrap_or_else(|| panic!("cases/xhale-coupled.toml sets nodes.propeller.config.{key}"))
}
