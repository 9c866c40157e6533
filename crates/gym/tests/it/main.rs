//! The conformance suite over the toy environments, and over broken ones it must catch.

use mason_gym::{BoxSpace, Env, EnvError, Info, MakeEnv, Pendulum, PointMassReach, Step, VecEnv, check_env};

#[test]
fn toy_environments_conform() {
    let envs: [(&str, &MakeEnv<'_>); 2] = [
        ("pendulum", &|| Ok(Box::new(Pendulum::default()))),
        ("point-mass", &|| Ok(Box::new(PointMassReach::default()))),
    ];
    for (name, make) in envs {
        let report = check_env(make, 3).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(report.episodes, 3);
        assert!(report.steps >= 3, "{name}: {report:?}");
    }
}

#[test]
fn pendulum_reward_follows_the_gymnasium_formula() {
    let mut env = Pendulum::default();
    // The cost is of the state before the action: −(θ² + 0.1 θ̇² + 0.001 u²), here with u = 0.
    let obs = env.reset(3).unwrap();
    let theta = obs[1].atan2(obs[0]);
    let step = env.step(&[0.0]).unwrap();
    let expected = -(theta * theta + 0.1 * obs[2] * obs[2]);
    assert!((step.reward - expected).abs() < 1e-5, "{} vs {expected}", step.reward);
}

#[test]
fn the_point_mass_expert_pushes_it_to_its_goal_and_terminates() {
    let mut env = PointMassReach::default();
    assert_eq!(env.expert_action(), None, "no expert outside an episode");
    for seed in 0..5 {
        let obs = env.reset(seed).unwrap();
        // A PD controller towards the goal: 4 (goal − x) − 2 v, saturated.
        let first = env.expert_action().unwrap();
        for i in 0..2 {
            assert!((first[i] - (4.0 * (obs[4 + i] - obs[i])).clamp(-1.0, 1.0)).abs() < 1e-6);
        }
        let terminated = (0..100).any(|_| {
            let step = env.step(&env.expert_action().unwrap()).unwrap();
            step.terminated && step.info["distance_m"] < 0.01
        });
        assert!(terminated, "seed {seed}: the expert never reached the goal");
    }
}

#[test]
fn a_vector_env_gives_each_envs_expert_action_for_its_own_state() {
    let mut venv =
        VecEnv::new((0..3).map(|_| Box::new(PointMassReach::default()) as Box<dyn Env>).collect(), 2).unwrap();
    venv.reset(7).unwrap();
    venv.step(&[vec![0.3, -0.2], vec![1.0, 1.0], vec![-1.0, 0.0]]).unwrap();
    let experts = venv.expert_actions().unwrap();
    for (i, action) in [[0.3, -0.2], [1.0, 1.0], [-1.0, 0.0]].iter().enumerate() {
        let mut env = PointMassReach::default();
        env.reset(7 + i as u64).unwrap();
        env.step(action).unwrap();
        assert_eq!(experts[i], env.expert_action(), "env {i}");
    }
    let mut pendulums = VecEnv::new(vec![Box::new(Pendulum::default()) as Box<dyn Env>], 1).unwrap();
    pendulums.reset(0).unwrap();
    assert_eq!(pendulums.expert_actions().unwrap(), vec![None], "a task without an expert has none");
}

/// A toy environment broken on purpose, to prove check_env catches it.
struct Broken<E> {
    inner: E,
    /// Ignore the seed given to reset and use this one.
    fixed_seed: Option<u64>,
    /// Report NaN rewards.
    nan_reward: bool,
    /// Forward the goal layout but give goal rewards off by this much.
    goal_reward_error: Option<f32>,
}

/// An environment naming a relative position its observation does not hold.
struct PointsPastTheEnd(PointMassReach);

impl Env for PointsPastTheEnd {
    fn observation_space(&self) -> &BoxSpace {
        self.0.observation_space()
    }
    fn action_space(&self) -> &BoxSpace {
        self.0.action_space()
    }
    fn max_episode_steps(&self) -> usize {
        self.0.max_episode_steps()
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        self.0.reset(seed)
    }
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        self.0.step(action)
    }
    fn relative_positions(&self) -> Vec<mason_gym::RelativePosition> {
        vec![mason_gym::RelativePosition { point: 0, origin: 4, len: 3 }]
    }
}

#[test]
fn check_env_catches_relative_positions_past_the_observation() {
    check_env(&|| Ok(Box::new(PointMassReach::default()) as Box<dyn Env>), 1).unwrap_or_else(|e| panic!("{e}"));
    let err = check_env(&|| Ok(Box::new(PointsPastTheEnd(PointMassReach::default())) as Box<dyn Env>), 1).unwrap_err();
    assert!(err.to_string().contains("reaches past the 6-value observation"), "{err}");
}

impl<E: Env> Env for Broken<E> {
    fn observation_space(&self) -> &BoxSpace {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &BoxSpace {
        self.inner.action_space()
    }
    fn max_episode_steps(&self) -> usize {
        self.inner.max_episode_steps()
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        self.inner.reset(self.fixed_seed.unwrap_or(seed))
    }
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        let step = self.inner.step(action)?;
        Ok(if self.nan_reward { Step { reward: f32::NAN, info: Info::new(), ..step } } else { step })
    }
    fn goal_layout(&self) -> Option<mason_gym::GoalLayout> {
        self.goal_reward_error.and(self.inner.goal_layout())
    }
    fn goal_reward(&self, achieved: &[f32], desired: &[f32], info: &Info) -> Result<f32, EnvError> {
        Ok(self.inner.goal_reward(achieved, desired, info)? + self.goal_reward_error.unwrap_or(0.0))
    }
}

#[test]
fn check_env_catches_an_environment_that_ignores_its_seed() {
    let make = || {
        Ok(Box::new(Broken {
            inner: PointMassReach::default(),
            fixed_seed: Some(1),
            nan_reward: false,
            goal_reward_error: None,
        }) as Box<dyn Env>)
    };
    let err = check_env(&make, 1).unwrap_err();
    assert!(err.to_string().contains("same initial observation"), "{err}");
}

#[test]
fn check_env_catches_nan_rewards() {
    let make = || {
        Ok(Box::new(Broken { inner: Pendulum::default(), fixed_seed: None, nan_reward: true, goal_reward_error: None })
            as Box<dyn Env>)
    };
    let err = check_env(&make, 1).unwrap_err();
    assert!(err.to_string().contains("reward NaN is not finite"), "{err}");
}

#[test]
fn check_env_catches_goal_rewards_that_disagree_with_the_step() {
    let make = |error| {
        move || {
            Ok(Box::new(Broken {
                inner: PointMassReach::default(),
                fixed_seed: None,
                nan_reward: false,
                goal_reward_error: Some(error),
            }) as Box<dyn Env>)
        }
    };
    check_env(&make(0.0), 2).unwrap();
    let err = check_env(&make(1e-3), 1).unwrap_err();
    assert!(err.to_string().contains("goal_reward gives"), "{err}");
}

#[test]
fn relabelled_point_mass_goals_reward_the_distance_to_them() {
    let env = PointMassReach::default();
    let layout = env.goal_layout().unwrap();
    assert_eq!(layout.observation_without_goal(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]), vec![0.0, 1.0, 2.0, 3.0]);
    let r = env.goal_reward(&[0.2, 0.2], &[0.5, 0.6], &Info::new()).unwrap();
    assert!((r + 0.5).abs() < 1e-6, "{r}");
    assert!(env.goal_reward(&[0.2], &[0.5, 0.6], &Info::new()).is_err());
}

#[test]
fn a_vector_env_equals_its_envs_stepped_in_turn() {
    use mason_gym::VecEnv;
    use rand::{Rng, SeedableRng};
    let n = 5;
    let make = || (0..n).map(|_| Box::new(PointMassReach::default()) as Box<dyn Env>).collect::<Vec<_>>();
    let mut vector = VecEnv::new(make(), 2).unwrap();
    let mut singles = make();
    let first = vector.reset(10).unwrap();
    for (i, env) in singles.iter_mut().enumerate() {
        assert_eq!(env.reset(10 + i as u64).unwrap(), first[i]);
    }
    let mut episodes = vec![0u64; n];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    for _ in 0..250 {
        let actions: Vec<Vec<f32>> =
            (0..n).map(|_| vec![rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)]).collect();
        let steps = vector.step(&actions).unwrap();
        for (i, env) in singles.iter_mut().enumerate() {
            let single = env.step(&actions[i]).unwrap();
            assert_eq!(steps[i].step, single, "env {i}");
            if single.terminated || single.truncated {
                episodes[i] += 1;
                let reset = env.reset(10 + episodes[i] * n as u64 + i as u64).unwrap();
                assert_eq!(steps[i].reset_observation.as_ref(), Some(&reset), "env {i} restarted with the next seed");
            } else {
                assert!(steps[i].reset_observation.is_none());
            }
        }
    }
    assert!(episodes.iter().all(|e| *e >= 2), "episodes ended and restarted: {episodes:?}");
}

#[test]
fn a_restored_vector_env_continues_as_the_original() {
    use mason_gym::VecEnv;
    let n = 3;
    let make = || (0..n).map(|_| Box::new(Pendulum::default()) as Box<dyn Env>).collect::<Vec<_>>();
    let action = |t: usize, i: usize| vec![((t * 7 + i * 3) as f32 * 0.1).sin()];
    let mut original = VecEnv::new(make(), 2).unwrap();
    original.reset(4).unwrap();
    let mut running: Vec<Vec<Vec<f32>>> = vec![Vec::new(); n];
    for t in 0..330 {
        let actions: Vec<Vec<f32>> = (0..n).map(|i| action(t, i)).collect();
        for (i, s) in original.step(&actions).unwrap().iter().enumerate() {
            if s.reset_observation.is_some() { running[i].clear() } else { running[i].push(actions[i].clone()) }
        }
    }
    let (base, episodes) = original.episode_counts();
    assert_eq!(episodes, &[1, 1, 1]);
    let mut restored = VecEnv::new(make(), 1).unwrap();
    restored.restore(base, episodes.to_vec(), &running).unwrap();
    for t in 330..450 {
        let actions: Vec<Vec<f32>> = (0..n).map(|i| action(t, i)).collect();
        assert_eq!(original.step(&actions).unwrap(), restored.step(&actions).unwrap(), "step {t}");
    }
    let err = restored.restore(base, vec![0; 2], &running).unwrap_err().to_string();
    assert!(err.contains("3 envs"), "{err}");
}

/// Ends every episode at its first step and records the seeds it was reset with.
struct SeedLog(PointMassReach, std::sync::Arc<std::sync::Mutex<Vec<u64>>>);

impl Env for SeedLog {
    fn observation_space(&self) -> &BoxSpace {
        self.0.observation_space()
    }
    fn action_space(&self) -> &BoxSpace {
        self.0.action_space()
    }
    fn max_episode_steps(&self) -> usize {
        1
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        self.1.lock().unwrap().push(seed);
        self.0.reset(seed)
    }
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        Ok(Step { terminated: true, ..self.0.step(action)? })
    }
}

#[test]
fn a_vector_env_with_a_structure_set_draws_every_seed_of_it_in_turn_and_no_other() {
    let log = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let envs = |n: usize| {
        (0..n).map(|_| Box::new(SeedLog(PointMassReach::default(), log.clone())) as Box<dyn Env>).collect::<Vec<_>>()
    };
    let mut wrapped = VecEnv::new(envs(2), 1).unwrap().with_structures(Some(5));
    wrapped.reset(3).unwrap();
    let action = vec![vec![0.0; 2]; 2];
    for _ in 0..6 {
        wrapped.step(&action).unwrap();
    }
    let mut seeds = log.lock().unwrap().clone();
    seeds.sort_unstable();
    // 14 episodes: 3, 4, 5, … 16 modulo 5.
    assert_eq!(seeds, [0, 0, 0, 1, 1, 1, 2, 2, 3, 3, 3, 4, 4, 4]);
    log.lock().unwrap().clear();
    let mut unbounded = VecEnv::new(envs(2), 1).unwrap();
    unbounded.reset(3).unwrap();
    unbounded.step(&action).unwrap();
    let mut seeds = log.lock().unwrap().clone();
    seeds.sort_unstable();
    assert_eq!(seeds, [3, 4, 5, 6]);
}
