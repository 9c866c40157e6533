//! Integration tests of plans, parts and COMPAS exchange.

mod bad_plans;
mod compas_exchange;
mod hostile;
mod hostile_json;
mod properties;
