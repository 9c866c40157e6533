//! Issue 16: every parser of user files, fed generated hostile input, answers with a value or an
//! error naming the file, never a panic.

use mason_model::{PartLibrary, Plan, PlanLimits, compas};
use proptest::prelude::*;

use crate::hostile_json::{cases, hostile_json};

/// An error names its origin.
fn names_origin(e: &mason_model::ModelError, origin: &str) -> Result<(), TestCaseError> {
    let text = e.to_string();
    prop_assert!(text.contains(origin), "error without its origin: {}", text);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    #[test]
    fn plan_json_never_panics(value in hostile_json()) {
        let text = value.to_string();
        match Plan::from_json_str(&text, "h.json") {
            // What parses is then checked as `mason plan check` does, without panicking either.
            Ok(plan) => { let _ = plan.check(&PartLibrary::default(), &PlanLimits::default(), "h.json"); }
            Err(e) => names_origin(&e, "h.json")?,
        }
    }

    #[test]
    fn plan_toml_never_panics(value in hostile_json(), junk in "[ -~\n]{0,40}") {
        let text = toml::to_string(&value).unwrap_or(junk);
        if let Err(e) = Plan::from_toml_str(&text, "h.toml") {
            names_origin(&e, "h.toml")?;
        }
    }

    #[test]
    fn compas_json_never_panics(value in hostile_json()) {
        if let Err(e) = compas::plan_from_value(&value, &PartLibrary::default(), "c.json") {
            names_origin(&e, "c.json")?;
        }
        let _ = compas::CompasBox::from_compas(&value, "c.json");
        let _ = compas::Frame::from_compas(&value, "c.json");
    }

    #[test]
    fn part_library_never_panics(value in hostile_json(), junk in "[ -~\n]{0,40}") {
        let text = toml::to_string(&serde_json::json!({ "parts": { "p": value } })).unwrap_or(junk);
        match PartLibrary::from_toml_str(&text, "lib.toml") {
            Ok(library) => prop_assert!(library.parts.values().all(|p| p.problem().is_none())),
            Err(e) => names_origin(&e, "lib.toml")?,
        }
    }
}
