//! Placement figures by situation (`place-structure`): where in a structure a placer fails; and
//! how well the sensors told the state (placement from sensed state).

use std::borrow::Borrow;
use std::collections::BTreeMap;

use mason_structures::Situation;
use serde::Serialize;

use crate::info as key;

/// A placement counts as a success within this distance of its target, m …
pub const SUCCESS_DISTANCE_M: f64 = 0.005;
/// … and this angle, degrees (`mason build`'s tolerances).
pub const SUCCESS_ANGLE_DEG: f64 = 2.0;

/// The figures of a group of placements.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlacementFigures {
    /// Placements in the group.
    pub episodes: usize,
    /// Mean final distance from the target, mm.
    pub mean_error_mm: f64,
    /// Median of it, mm.
    pub median_error_mm: f64,
    /// Its 95th percentile (nearest rank), mm.
    pub p95_error_mm: f64,
    /// Share within 5 mm and 2°.
    pub within_5mm_2deg: f64,
    /// The farthest a part placed before it moved, in any of them, mm.
    pub max_disturbance_mm: f64,
}

/// Figures over every placement and by situation ([`Situation::groups`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SituationReport {
    /// Every placement.
    pub all: PlacementFigures,
    /// By group: `alone`, `beside 1`, `on 2`, `course 3+`, `heading 0-45`, `upright`, ….
    pub by_situation: BTreeMap<String, PlacementFigures>,
}

/// One placement's outcome, from its episode's last info.
struct Outcome {
    error_m: f64,
    angle_deg: f64,
    disturbance_m: f64,
    groups: Vec<String>,
}

fn outcome<K: Borrow<str> + Ord>(info: &BTreeMap<K, f64>) -> Option<Outcome> {
    let get = |k: &str| info.get(k).copied();
    let situation = Situation {
        beside: get(key::BESIDE)? as usize,
        on: get(key::ON)? as usize,
        course: get(key::COURSE)? as usize,
        upright: get(key::UPRIGHT)? > 0.5,
        heading_deg: get(key::HEADING_DEG)? as u32,
    };
    Some(Outcome {
        error_m: get(key::FINAL_ERROR_M)?,
        angle_deg: get(key::ROTATION_ERROR_DEG)?,
        disturbance_m: get(key::DISTURBANCE_M).unwrap_or(0.0),
        groups: situation.groups(),
    })
}

fn figures(outcomes: &[&Outcome]) -> PlacementFigures {
    let n = outcomes.len().max(1) as f64;
    let mut errors: Vec<f64> = outcomes.iter().map(|o| o.error_m * 1e3).collect();
    errors.sort_by(f64::total_cmp);
    let rank = |q: f64| nearest_rank(&errors, q);
    PlacementFigures {
        episodes: outcomes.len(),
        mean_error_mm: errors.iter().sum::<f64>() / n,
        median_error_mm: mason_gym::upper_median(&errors),
        p95_error_mm: rank(0.95),
        within_5mm_2deg: outcomes
            .iter()
            .filter(|o| o.error_m <= SUCCESS_DISTANCE_M && o.angle_deg <= SUCCESS_ANGLE_DEG)
            .count() as f64
            / n,
        max_disturbance_mm: outcomes.iter().map(|o| o.disturbance_m * 1e3).fold(0.0, f64::max),
    }
}

/// The `q` quantile of sorted `values` by nearest rank (NaN when empty).
fn nearest_rank(sorted: &[f64], q: f64) -> f64 {
    sorted.get(((q * sorted.len() as f64).ceil() as usize).saturating_sub(1)).copied().unwrap_or(f64::NAN)
}

/// How well the depth camera told the state the policy (or the scripted placer) acted on.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SensingReport {
    /// Episodes with sensed state.
    pub episodes: usize,
    /// The estimate of where the part sat in the fingers against the truth: mean, mm …
    pub in_hand_mean_mm: f64,
    /// … its 95th percentile (nearest rank) …
    pub in_hand_p95_mm: f64,
    /// … and largest, mm; …
    pub in_hand_max_mm: f64,
    /// … its largest rotation error, degrees.
    pub in_hand_max_deg: f64,
    /// The largest error of the placed parts' poses given in an episode, mean over the episodes
    /// (tasks with placed parts), mm …
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placed_mean_mm: Option<f64>,
    /// … and the largest in any, mm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placed_max_mm: Option<f64>,
}

/// The sensors' figures of the episodes whose last infos are `finals`; `None` unless every one
/// was sensed.
pub fn sensing_report<'a, K: Borrow<str> + Ord + 'a>(
    finals: impl IntoIterator<Item = &'a BTreeMap<K, f64>>,
) -> Option<SensingReport> {
    let mut in_hand = Vec::new();
    let (mut worst_deg, mut placed) = (0.0f64, Vec::new());
    for info in finals {
        in_hand.push(*info.get(key::IN_HAND_ERROR_MM)?);
        worst_deg = worst_deg.max(*info.get(key::IN_HAND_ERROR_DEG)?);
        placed.extend(info.get(key::PLACED_ESTIMATE_ERROR_MM).copied());
    }
    if in_hand.is_empty() {
        return None;
    }
    in_hand.sort_by(f64::total_cmp);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    Some(SensingReport {
        episodes: in_hand.len(),
        in_hand_mean_mm: mean(&in_hand),
        in_hand_p95_mm: nearest_rank(&in_hand, 0.95),
        in_hand_max_mm: in_hand[in_hand.len() - 1],
        in_hand_max_deg: worst_deg,
        placed_mean_mm: (!placed.is_empty()).then(|| mean(&placed)),
        placed_max_mm: placed.iter().copied().reduce(f64::max),
    })
}

/// The report of the episodes whose last infos are `finals` (a step's [`mason_gym::Info`], or the
/// same with owned keys); `None` unless every one names its
/// situation (a `place-structure` episode's does).
pub fn situation_report<'a, K: Borrow<str> + Ord + 'a>(
    finals: impl IntoIterator<Item = &'a BTreeMap<K, f64>>,
) -> Option<SituationReport> {
    let outcomes: Vec<Outcome> = finals.into_iter().map(outcome).collect::<Option<_>>()?;
    if outcomes.is_empty() {
        return None;
    }
    let mut groups: BTreeMap<String, Vec<&Outcome>> = BTreeMap::new();
    for o in &outcomes {
        for g in &o.groups {
            groups.entry(g.clone()).or_default().push(o);
        }
    }
    Some(SituationReport {
        all: figures(&outcomes.iter().collect::<Vec<_>>()),
        by_situation: groups.into_iter().map(|(g, os)| (g, figures(&os))).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mason_gym::Info;

    fn info(error_mm: f64, angle_deg: f64, beside: f64, on: f64, course: f64) -> Info {
        let mut i = Info::new();
        for (k, v) in [
            (key::FINAL_ERROR_M, error_mm * 1e-3),
            (key::ROTATION_ERROR_DEG, angle_deg),
            (key::BESIDE, beside),
            (key::ON, on),
            (key::COURSE, course),
            (key::UPRIGHT, 0.0),
            (key::HEADING_DEG, 100.0),
            (key::DISTURBANCE_M, 0.0004),
        ] {
            i.insert(k, v);
        }
        i
    }

    #[test]
    fn the_sensing_report_summarises_the_estimators_errors_and_needs_every_episode_sensed() {
        let sensed = |mm: f64, deg: f64, placed: Option<f64>| {
            let mut i = info(1.0, 0.1, 0.0, 0.0, 1.0);
            i.insert(key::IN_HAND_ERROR_MM, mm);
            i.insert(key::IN_HAND_ERROR_DEG, deg);
            if let Some(p) = placed {
                i.insert(key::PLACED_ESTIMATE_ERROR_MM, p);
            }
            i
        };
        let finals = [sensed(1.0, 0.2, Some(0.5)), sensed(3.0, 0.1, None), sensed(2.0, 0.4, Some(1.5))];
        let r = sensing_report(&finals).unwrap();
        assert_eq!((r.episodes, r.in_hand_p95_mm, r.in_hand_max_mm, r.in_hand_max_deg), (3, 3.0, 3.0, 0.4));
        assert!((r.in_hand_mean_mm - 2.0).abs() < 1e-12);
        assert_eq!((r.placed_mean_mm, r.placed_max_mm), (Some(1.0), Some(1.5)));
        assert_eq!(sensing_report(&[sensed(1.0, 0.2, None), info(1.0, 0.1, 0.0, 0.0, 1.0)]), None);
        assert_eq!(sensing_report(&[sensed(1.0, 0.2, None)]).unwrap().placed_max_mm, None);
    }

    #[test]
    fn placements_are_counted_in_every_group_they_belong_to() {
        let finals = [info(1.0, 0.1, 0.0, 0.0, 1.0), info(3.0, 3.0, 1.0, 0.0, 1.0), info(20.0, 0.5, 0.0, 2.0, 3.0)];
        let report = situation_report(&finals).unwrap();
        assert_eq!(report.all.episodes, 3);
        assert!((report.all.mean_error_mm - 8.0).abs() < 1e-9);
        assert_eq!((report.all.median_error_mm, report.all.p95_error_mm), (3.0, 20.0));
        assert!((report.all.within_5mm_2deg - 1.0 / 3.0).abs() < 1e-9, "3 mm but 3° does not count");
        assert!((report.all.max_disturbance_mm - 0.4).abs() < 1e-9);
        let group = |g: &str| report.by_situation.get(g).map(|f| f.episodes);
        assert_eq!(
            (group("alone"), group("beside 1"), group("on 2"), group("course 3+")),
            (Some(1), Some(1), Some(1), Some(1))
        );
        assert_eq!((group("heading 90-135"), group("on edge"), group("upright")), (Some(3), Some(3), None));
        // Episodes without situations (another task's) give no report.
        assert!(situation_report(&[Info::new()]).is_none());
        let owned: Vec<BTreeMap<String, f64>> =
            finals.iter().map(|i| i.iter().map(|(k, v)| (k.to_string(), *v)).collect()).collect();
        assert_eq!(situation_report(&owned), Some(report));
    }
}
