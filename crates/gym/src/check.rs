use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{Env, EnvError, Step};

/// Builds a fresh environment of one task: [`check_env`] needs several, a trainer one per worker
/// (hence `Sync`).
pub type MakeEnv<'a> = dyn Fn() -> Result<Box<dyn Env>, EnvError> + Sync + 'a;

/// What [`check_env`] ran.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckReport {
    /// Episodes run to their end.
    pub episodes: usize,
    /// Steps taken in those episodes.
    pub steps: usize,
    /// Mean undiscounted return of those episodes under random actions.
    pub mean_return: f64,
}

fn fail<T>(what: String) -> Result<T, EnvError> {
    Err(EnvError::Nonconforming(what))
}

/// One episode's trajectory under seeded random actions: observations and steps.
struct Trajectory {
    first: Vec<f32>,
    steps: Vec<Step>,
}

/// Runs one episode from `seed` with random actions seeded by `seed`, checking every step
/// against the spaces. `scribble` overwrites each returned observation afterwards, to prove the
/// environment does not keep using the buffers it handed out.
fn episode(env: &mut dyn Env, seed: u64, scribble: bool) -> Result<Trajectory, EnvError> {
    let first = env.reset(seed)?;
    if !env.observation_space().contains(&first) {
        return fail(format!(
            "seed {seed}: reset observation {first:?} is outside the observation space or not finite"
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6d61_736f_6e00);
    let mut steps = Vec::new();
    for t in 0..=env.max_episode_steps() {
        let action = env.action_space().sample(&mut rng);
        let mut step = env.step(&action)?;
        if !env.observation_space().contains(&step.observation) {
            return fail(format!(
                "seed {seed} step {t}: observation {:?} outside the space or not finite",
                step.observation
            ));
        }
        if !step.reward.is_finite() {
            return fail(format!("seed {seed} step {t}: reward {} is not finite", step.reward));
        }
        if step.terminated && step.truncated {
            return fail(format!("seed {seed} step {t}: both terminated and truncated"));
        }
        let done = step.terminated || step.truncated;
        let record = step.clone();
        if scribble {
            step.observation.fill(f32::NAN);
        }
        steps.push(record);
        if done {
            return Ok(Trajectory { first, steps });
        }
    }
    fail(format!("seed {seed}: episode ran past max_episode_steps {} without ending", env.max_episode_steps()))
}

fn same(a: &Trajectory, b: &Trajectory) -> bool {
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    bits(&a.first) == bits(&b.first)
        && a.steps.len() == b.steps.len()
        && a.steps.iter().zip(&b.steps).all(|(x, y)| {
            bits(&x.observation) == bits(&y.observation)
                && x.reward.to_bits() == y.reward.to_bits()
                && (x.terminated, x.truncated) == (y.terminated, y.truncated)
        })
}

/// A goal-conditioned task's [`Env::goal_reward`] of the goals in each step's observation must be
/// the step's reward, or hindsight relabelling learns from wrong rewards.
fn check_goal_rewards(env: &dyn Env, seed: u64, trajectory: &Trajectory) -> Result<(), EnvError> {
    let Some(layout) = env.goal_layout() else { return Ok(()) };
    let dim = env.observation_space().dim();
    if layout.achieved.len() != layout.dim() || layout.achieved.end > dim || layout.desired.end > dim {
        return fail(format!("goal layout {layout:?} does not fit a {dim}-value observation"));
    }
    for (t, step) in trajectory.steps.iter().enumerate() {
        let o = &step.observation;
        let reward = env.goal_reward(&o[layout.achieved.clone()], &o[layout.desired.clone()], &step.info)?;
        if reward.to_bits() != step.reward.to_bits() {
            return fail(format!(
                "seed {seed} step {t}: goal_reward gives {reward}, the step's reward is {}",
                step.reward
            ));
        }
    }
    Ok(())
}

/// The conformance suite every environment must pass: spaces well formed; bad actions and steps
/// outside an episode are errors, not panics; observations inside the space and finite; rewards
/// finite; episodes end by `max_episode_steps`; the same seed gives the same trajectory bit for
/// bit, on a fresh environment and on a reused one; different seeds give different starts; and
/// overwriting returned observations changes nothing (no aliasing of internal state); relative
/// positions lie inside the observation; and a goal-conditioned task's goal reward reproduces
/// every step's reward.
pub fn check_env(make: &MakeEnv<'_>, episodes: usize) -> Result<CheckReport, EnvError> {
    let mut env = make()?;
    let (obs, act) = (env.observation_space().clone(), env.action_space().clone());
    if obs.dim() == 0 || act.dim() == 0 || obs.high.len() != obs.dim() || act.high.len() != act.dim() {
        return fail("empty or ragged observation or action space".into());
    }
    if obs
        .low
        .iter()
        .zip(&obs.high)
        .chain(act.low.iter().zip(&act.high))
        .any(|(lo, hi)| lo.partial_cmp(hi).is_none_or(|o| o.is_gt()))
    {
        return fail("a space has a lower bound above its upper bound".into());
    }
    if act.low.iter().chain(&act.high).any(|b| !b.is_finite()) {
        return fail("the action space must be bounded".into());
    }
    if let Some(r) = env.relative_positions().iter().find(|r| !r.fits(obs.dim())) {
        return fail(format!("relative position {r:?} is empty or reaches past the {}-value observation", obs.dim()));
    }
    if let Some(set) = env.observation_set().filter(|s| !s.fits(obs.dim())) {
        return fail(format!("observation set {set:?} reaches past the {}-value observation", obs.dim()));
    }
    let zero = vec![0.0; act.dim()];
    if !matches!(env.step(&zero), Err(EnvError::NotReset)) {
        return fail("step before reset must be EnvError::NotReset".into());
    }
    let first = env.reset(0)?;
    if let Some(set) = env.observation_set() {
        for slot in first[set.start..set.end()].chunks(set.len) {
            if !(slot[0] == 1.0 || (slot[0] == 0.0 && slot.iter().all(|v| *v == 0.0))) {
                return fail(format!(
                    "a slot of the observation set {set:?} is {slot:?}: expected a flag of 1, or all zeros"
                ));
            }
        }
    }
    if !matches!(env.step(&vec![0.0; act.dim() + 1]), Err(EnvError::InvalidAction(_))) {
        return fail("an action of the wrong length must be EnvError::InvalidAction".into());
    }
    let mut nan = zero.clone();
    nan[0] = f32::NAN;
    if !matches!(env.step(&nan), Err(EnvError::InvalidAction(_))) {
        return fail("a NaN action must be EnvError::InvalidAction".into());
    }

    let mut steps = 0;
    let mut total_return = 0.0;
    for seed in 0..episodes.max(1) as u64 {
        let reused = episode(env.as_mut(), seed, false)?;
        if !matches!(env.step(&zero), Err(EnvError::NotReset)) {
            return fail(format!("seed {seed}: stepping a finished episode must be EnvError::NotReset"));
        }
        let fresh = episode(make()?.as_mut(), seed, false)?;
        if !same(&reused, &fresh) {
            return fail(format!(
                "seed {seed}: a reused and a fresh environment disagree (reset must restore everything)"
            ));
        }
        let scribbled = episode(make()?.as_mut(), seed, true)?;
        if !same(&fresh, &scribbled) {
            return fail(format!("seed {seed}: overwriting returned observations changed the trajectory (aliasing)"));
        }
        check_goal_rewards(env.as_ref(), seed, &fresh)?;
        steps += fresh.steps.len();
        total_return += fresh.steps.iter().map(|s| f64::from(s.reward)).sum::<f64>();
    }
    let starts: Vec<Vec<u32>> = (0..4)
        .map(|s| env.reset(100 + s).map(|o| o.iter().map(|x| x.to_bits()).collect()))
        .collect::<Result<_, _>>()?;
    for i in 0..starts.len() {
        for j in i + 1..starts.len() {
            if starts[i] == starts[j] {
                return fail(format!("seeds {} and {} give the same initial observation", 100 + i, 100 + j));
            }
        }
    }
    Ok(CheckReport { episodes: episodes.max(1), steps, mean_return: total_return / episodes.max(1) as f64 })
}
