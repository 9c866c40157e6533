//! The update and training benchmarks (`mason bench td3`, `mason bench train`): gradient steps
//! per second against the matrix products' ceiling, the cost of subnormal Adam moments, and
//! environment steps per second of short training runs.

use std::path::Path;

use crate::{Median, median};
use burn::tensor::{Device, FloatDType, Tensor};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use mason_td3::thread_pool;
use mason_td3::{
    Batch, FLUSH_SUBNORMALS_EVERY, TaskSpec, Td3, Td3Config, Td3Error, TimeSpent, Trainer, tensor_from, tensor_to_vec,
};

/// Observation and action sizes of the update benchmark, as the SB3 peer
/// (`benches/peers/sb3_td3_update.py`) has them, so the two time the same networks.
pub const UPDATE_SIZES: (usize, usize) = (80, 7);

/// Floating-point operations of one TD3 gradient step (matrix products only): the target
/// (actor target + critic targets forward), the critic update (forward, weight gradients, input
/// gradients below the first layer) and, every `policy_delay` steps, the actor update (actor
/// forward and backward, Q₁ forward and its input gradients).
pub fn update_flops(obs: usize, act: usize, config: &Td3Config) -> f64 {
    let (hidden, batch, delay) = (&config.hidden, config.batch_size, config.policy_delay as usize);
    let macs = |sizes: &[usize]| sizes.windows(2).map(|w| (w[0] * w[1]) as f64).sum::<f64>();
    let without_first = |sizes: &[usize]| macs(&sizes[1..]);
    let actor: Vec<usize> = [obs].into_iter().chain(hidden.iter().copied()).chain([act]).collect();
    let critic: Vec<usize> = [obs + act].into_iter().chain(hidden.iter().copied()).chain([1]).collect();
    let c = config.n_critics as f64;
    let target = macs(&actor) + c * macs(&critic);
    let critic_update = c * (2.0 * macs(&critic) + without_first(&critic));
    let actor_update = macs(&actor) + macs(&critic) + macs(&critic) + macs(&actor) + without_first(&actor);
    2.0 * batch as f64 * (target + critic_update + actor_update / delay as f64)
}

/// Gradient steps per second of [`Td3::train_step`] on `batch` with `threads` threads: `runs`
/// runs of `steps` steps each, after five to warm up.
pub fn gradient_steps_per_s(
    config: &Td3Config,
    batch: &Batch,
    threads: usize,
    runs: usize,
    steps: usize,
    device: &Device,
) -> Result<Median, Td3Error> {
    let (obs, act) = (batch.observations.len() / batch.len, batch.actions.len() / batch.len);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let (runs, steps) = (runs.max(1), steps.max(1));
    let mut rates = Vec::with_capacity(runs);
    thread_pool(threads)?.install(|| {
        let mut agent = Td3::new(obs, act, config, &mut rng, device);
        for _ in 0..5 {
            agent.train_step(batch, &mut rng, 1e-4);
        }
        for _ in 0..runs {
            let started = std::time::Instant::now();
            for _ in 0..steps {
                agent.train_step(batch, &mut rng, 1e-4);
            }
            rates.push(steps as f64 / started.elapsed().as_secs_f64());
        }
    });
    Ok(median(rates))
}

/// GFLOP/s of the update's dominant product, 256 × 400 by 400 × 300, on one thread (the best of
/// three runs of 200), in `precision`: f32 is what the networks run in and how close the update
/// runs to it; bf16 is burn-flex's own bf16 product (which widens to f32), measured against it.
pub fn matmul_gflops_1_thread(precision: FloatDType, device: &Device) -> Result<f64, Td3Error> {
    let a = Tensor::<2>::ones([256, 400], device).cast(precision);
    let b = Tensor::<2>::ones([400, 300], device).cast(precision);
    best_product_gflops(|| drop(a.clone().matmul(b.clone()).into_data()))
}

/// GFLOP/s of the same product through [`mason_td3::bf16::matmul`] (operands packed to bf16 on
/// each call, as the update does), on one thread, the best of three runs of 200.
pub fn bf16_kernel_gflops_1_thread() -> Result<f64, Td3Error> {
    let device = Device::flex();
    let a = Tensor::<3>::ones([1, 256, 400], &device);
    let b = Tensor::<3>::ones([1, 400, 300], &device);
    best_product_gflops(|| drop(mason_td3::bf16::matmul(a.clone(), b.clone()).into_data()))
}

/// GFLOP/s of `product`, a 256 × 400 × 300 matrix product, on one thread: the best of three runs
/// of 200.
fn best_product_gflops(product: impl Fn() + Send + Sync) -> Result<f64, Td3Error> {
    Ok(thread_pool(1)?.install(|| {
        let reps = 200;
        let mut best = 0.0f64;
        for _ in 0..3 {
            let started = std::time::Instant::now();
            for _ in 0..reps {
                product();
            }
            best = best.max(2.0 * 256.0 * 400.0 * 300.0 * reps as f64 / started.elapsed().as_secs_f64() / 1e9);
        }
        best
    }))
}

/// What [`subnormal_moments_penalty`] measures.
#[derive(Clone, Debug, Serialize)]
pub struct SubnormalFigures {
    /// Units of each critic's second hidden layer held shut.
    pub dead_units_per_critic: usize,
    /// Subnormal moment values planted.
    pub subnormal_moments_planted: usize,
    /// Subnormal values left after the runs without flushing.
    pub subnormal_moments_after_the_stuck_runs: usize,
    /// … and after the flushed runs.
    pub subnormal_moments_after_the_flushed_runs: usize,
    /// Flushed over stuck gradient steps/s (medians).
    pub speedup_of_flushing: f64,
    /// Gradient steps/s with the moments stuck.
    pub gradient_steps_per_s_stuck: Median,
    /// Gradient steps/s after flushing them.
    pub gradient_steps_per_s_flushed: Median,
}

/// Gradient steps/s on one thread with a third of the critics' second-layer units dead and their
/// Adam moments stuck at the smallest subnormal (as a 500k-step place-wall run's critics were),
/// before and after [`mason_td3::Adam::flush_subnormal_moments`].
pub fn subnormal_moments_penalty(
    batch: &Batch,
    runs: usize,
    steps: usize,
    device: &Device,
) -> Result<SubnormalFigures, Td3Error> {
    let (runs, steps) = (runs.max(1), steps.max(1));
    if (runs * steps) as u64 + 1 >= FLUSH_SUBNORMALS_EVERY {
        return Err(Td3Error::Config(format!(
            "runs × steps must stay under {FLUSH_SUBNORMALS_EVERY} gradient steps, the flush interval"
        )));
    }
    let config = Td3Config::default();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (obs, act) = (batch.observations.len() / batch.len, batch.actions.len() / batch.len);
    let mut agent = Td3::new(obs, act, &config, &mut rng, device);
    // Dead units: the second hidden layer's first third never opens.
    let (shape, mut bias) = tensor_to_vec(&agent.critic.params[3]);
    let dead = shape[2] / 3;
    bias.chunks_mut(shape[2]).for_each(|member| member[..dead].fill(-1e4));
    agent.critic.params[3] = tensor_from(bias, shape, device);
    agent.train_step(batch, &mut rng, 1e-4);
    // The moments of what feeds them and what they feed where a long run leaves them: 2⁻¹⁴⁹, which
    // β₁ and β₂ no longer shrink.
    let stuck = f32::from_bits(1);
    let reaches_dead = |param: usize, [_, rows, cols]: [usize; 3], at: usize| match param {
        2 | 3 => at % cols < dead,
        4 => at / cols % rows < dead,
        _ => false,
    };
    let planted = agent
        .critic_optimizer
        .export()
        .into_iter()
        .enumerate()
        .map(|(param, state)| {
            state.map(|(time, m, v)| {
                let (shape, mut m) = tensor_to_vec(&m);
                let mut v = tensor_to_vec(&v).1;
                for at in (0..m.len()).filter(|at| reaches_dead(param, shape, *at)) {
                    (m[at], v[at]) = (stuck, stuck);
                }
                (time, tensor_from(m, shape, device), tensor_from(v, shape, device))
            })
        })
        .collect();
    agent.critic_optimizer.import(planted);
    let subnormal = |agent: &Td3| -> usize {
        let moments = agent.critic_optimizer.export().into_iter().flatten().flat_map(|(_, m, v)| [m, v]);
        moments.map(|t| tensor_to_vec(&t).1.iter().filter(|x| x.is_subnormal()).count()).sum()
    };
    // The two agents take turns, so the machine's noise falls on both alike.
    let planted = subnormal(&agent);
    let mut flushed = agent.clone();
    flushed.critic_optimizer.flush_subnormal_moments();
    let pool = thread_pool(1)?;
    let (mut stuck_runs, mut flushed_runs) = (Vec::new(), Vec::new());
    for _ in 0..runs {
        for (agent, rates) in [(&mut agent, &mut stuck_runs), (&mut flushed, &mut flushed_runs)] {
            let started = std::time::Instant::now();
            pool.install(|| {
                for _ in 0..steps {
                    agent.train_step(batch, &mut rng, 1e-4);
                }
            });
            rates.push(steps as f64 / started.elapsed().as_secs_f64());
        }
    }
    let (stuck, left) = (median(stuck_runs), subnormal(&agent));
    let flushed_rate = median(flushed_runs);
    Ok(SubnormalFigures {
        dead_units_per_critic: dead,
        subnormal_moments_planted: planted,
        subnormal_moments_after_the_stuck_runs: left,
        subnormal_moments_after_the_flushed_runs: subnormal(&flushed),
        speedup_of_flushing: flushed_rate.median / stuck.median,
        gradient_steps_per_s_stuck: stuck,
        gradient_steps_per_s_flushed: flushed_rate,
    })
}

/// Environment steps per second of one training run of `config` on `task` (in a fresh folder
/// `scratch/<task>-<run>`, removed after), training included, and where its time went.
pub fn training_steps_per_s(
    task: &TaskSpec<'_>,
    config: &Td3Config,
    run: usize,
    scratch: &Path,
    device: &Device,
) -> Result<(f64, TimeSpent), Td3Error> {
    let dir = scratch.join(format!("{}-{run}", task.name));
    let trained = Trainer::create(task, config.clone(), &dir, device).and_then(|mut trainer| trainer.run(false));
    std::fs::remove_dir_all(&dir).ok();
    let summary = trained?;
    Ok((summary.steps as f64 / summary.time_s, summary.time_spent))
}

/// The median of runs' rates, and where the median run's time went.
pub fn median_run(runs: &[(f64, TimeSpent)]) -> (Median, TimeSpent) {
    let rate = median(runs.iter().map(|r| r.0).collect());
    let middle = runs.iter().position(|r| r.0 == rate.median).expect("the median is a run's");
    (rate, runs[middle].1)
}
