//! How the Hops client reacts to a solve's answer, replayed from compute.rhino3d's source
//! (`src/hops/RemoteDefinition.cs`, `Solve`; `HopsComponent.cs`, `DefineInputsAndOutputs`), so the
//! tests can check every answer the server gives against what Grasshopper will do with it.

use serde_json::Value;

/// What Hops does with one answer.
#[derive(Debug, PartialEq)]
pub enum Reaction {
    /// Shows the errors (and warnings) on the component, sets any outputs, and stops.
    Shows { errors: Vec<String> },
    /// Fetches the metadata again, rebuilds the component's inputs and outputs, and solves again
    /// with the same inputs: a definition gone stale. For any other error it loops.
    Rebuilds,
    /// Cannot read the answer as its `Schema` (the body is not a JSON object of lists): the
    /// component reports "could not reach the compute server", whatever the server said.
    Unreadable,
}

/// `RemoteDefinition.Solve` after the POST, for a server path (no local file to upload):
/// - the body is deserialised as `Resthopper.IO.Schema` (`values`, `errors` and `warnings` lists,
///   each empty when absent); an answer that does not deserialise leaves it null, and the next
///   read of `schema.Errors` or `schema.Values` throws;
/// - a 408 shows "Request timeout";
/// - a 500 whose first error is "Bad inputs" (any case), or an answer with values whose count is
///   not the component's outputs', rebuilds the definition;
/// - anything else is returned and `SetComponentOutputs` shows its errors.
pub fn reaction(status: u16, body: &str, outputs: usize) -> Reaction {
    let Some(schema) = serde_json::from_str::<Value>(body).ok().filter(Value::is_object) else {
        return if status == 408 {
            Reaction::Shows { errors: vec!["Request timeout".into()] }
        } else {
            Reaction::Unreadable
        };
    };
    let list = |key: &str| -> Option<Vec<Value>> {
        match schema.get(key) {
            None | Some(Value::Null) => Some(Vec::new()),
            Some(Value::Array(items)) => Some(items.clone()),
            Some(_) => None,
        }
    };
    let (Some(values), Some(errors)) = (list("values"), list("errors")) else { return Reaction::Unreadable };
    let errors: Vec<String> = errors.iter().map(|e| e.as_str().unwrap_or_default().to_owned()).collect();
    if status == 408 {
        return Reaction::Shows { errors: vec!["Request timeout".into()] };
    }
    let bad_inputs = status == 500 && errors.first().is_some_and(|e| e.eq_ignore_ascii_case("Bad inputs"));
    if bad_inputs || (!values.is_empty() && values.len() != outputs) {
        return Reaction::Rebuilds;
    }
    Reaction::Shows { errors }
}

/// `AccessFromInput`: item access for `AtLeast 1, AtMost 1` only, tree for `-1, -1`, else list.
/// `DefineInputsAndOutputs` marks an input optional when `AtLeast` is 0; one that is neither
/// optional nor given a default makes Grasshopper refuse to solve while it is unconnected.
pub fn may_be_left_unconnected(input: &Value) -> bool {
    input["AtLeast"] == 0 || !input["Default"].is_null()
}

#[test]
fn the_rules_read_as_the_source_does() {
    assert_eq!(reaction(500, r#"{"errors": ["Bad inputs", "x"]}"#, 3), Reaction::Rebuilds);
    assert_eq!(reaction(500, r#"{"errors": ["bad inputs"]}"#, 3), Reaction::Rebuilds);
    assert_eq!(
        reaction(400, r#"{"errors": ["Bad inputs"]}"#, 3),
        Reaction::Shows { errors: vec!["Bad inputs".into()] }
    );
    assert_eq!(
        reaction(500, r#"{"errors": ["input X: bad"]}"#, 3),
        Reaction::Shows { errors: vec!["input X: bad".into()] }
    );
    assert_eq!(reaction(200, r#"{"values": [{}, {}]}"#, 3), Reaction::Rebuilds);
    assert_eq!(reaction(404, "", 3), Reaction::Unreadable);
    assert_eq!(reaction(408, "", 3), Reaction::Shows { errors: vec!["Request timeout".into()] });
}
