//! N environments stepped on a pool of threads, with independent seeds and auto-reset.
//!
//! Environments are built *on* the thread that steps them (renderers are bound to threads) and
//! never move, so each thread owns a fixed, contiguous block of envs. Env `i` runs episode `e`
//! with seed [`episode_seed`]`(base_seed, i, e)`, and an env's next state depends only on its
//! own actions, so results do not depend on the number of threads or on their timing.
//!
//! Hand-off without a channel round trip per step (as EnvPool's thread pool does): the caller
//! appends tasks to a worker's inbox and bumps its atomic task count; a worker that finds its
//! count at zero spins for at most [`SPIN`] before parking, and is unparked only if it parked.
//! Finished steps go to one completion queue with an atomic count that the caller spins on
//! (again bounded, then parks). With the random-action benchmarks and typical policies the
//! next step arrives within the spin, so no thread is put to sleep and woken per step.
//!
//! Two modes:
//! - **synchronous** ([`VecEnv::new`]): `step` takes one action per env and returns all of
//!   them, in env order. With `threads` = K the caller's thread is one of the K: it steps
//!   block 0 itself while K-1 workers step the others (1 thread: no worker at all).
//! - **asynchronous** ([`VecEnv::new_async`], EnvPool's `batch_size`): `reset` and `step`
//!   return the first M envs to finish (`BatchStep::env_ids`); the next `step` takes the
//!   actions for exactly those envs, while the others keep running on K workers.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering::SeqCst};
use std::sync::mpsc::channel;
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::{JoinHandle, Thread};
use std::time::{Duration, Instant};

use crate::pixels::render_seconds_on_this_thread;
use crate::{episode_seed, Env, EnvError, Observation, Pixels, TaskSpec, TimeStep};

/// Builds environment `i` of a vectorised set.
pub type EnvFactory = Arc<dyn Fn(usize) -> Result<Box<dyn Env>, EnvError> + Send + Sync>;

/// How long a thread waiting for work (or for results) spins before it parks. Long enough to
/// bridge the caller's work between two steps, short enough not to steal a loaded core.
pub const SPIN: Duration = Duration::from_micros(50);

/// One finished episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeStats {
    pub env_index: usize,
    pub episode_return: f64,
    pub length: usize,
    /// `success` at the final step (false for tasks without success).
    pub success: bool,
    /// `success` at any step of the episode.
    pub success_any: bool,
}

/// The result of a vectorised reset or step, laid out for learning.
#[derive(Clone, Debug, Default)]
pub struct BatchStep {
    /// The env of each row: `0..num_envs` in synchronous mode; in asynchronous mode the envs
    /// that finished first (ascending), whose actions the next `step` takes in this order.
    pub env_ids: Vec<usize>,
    /// `[rows, state_dim]`, f32: the observation to act on next (after auto-reset).
    pub states: Vec<f32>,
    /// Per row, when pixels are enabled.
    pub pixels: Option<Vec<Pixels>>,
    pub rewards: Vec<f64>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    pub success: Vec<Option<bool>>,
    /// For envs whose episode ended at this step: the episode's last observation (needed to
    /// bootstrap truncated episodes), before the auto-reset replaced it.
    pub final_obs: Vec<Option<Observation>>,
    /// Episodes that ended at this step.
    pub episodes: Vec<EpisodeStats>,
    /// Seconds spent inside the environments (summed over envs, so with several threads it
    /// can exceed the wall-clock), and the part of it spent rendering. Trainers use the ratio
    /// to split their collection time into physics and rendering.
    pub env_seconds: f64,
    pub render_seconds: f64,
}

struct Slot {
    env: Box<dyn Env>,
    index: usize,
    base_seed: u64,
    episode: u64,
    ret: f64,
    len: usize,
    success_any: bool,
}

struct SlotStep {
    ts: TimeStep,
    final_obs: Option<Observation>,
    stats: Option<EpisodeStats>,
    env_seconds: f64,
    render_seconds: f64,
}

type Done = (usize, Result<SlotStep, EnvError>);

enum Task {
    Reset,
    Step(Vec<f64>),
}

impl Slot {
    fn new(factory: &EnvFactory, index: usize, base_seed: u64) -> Result<Self, EnvError> {
        Ok(Slot {
            env: factory(index)?,
            index,
            base_seed,
            episode: 0,
            ret: 0.0,
            len: 0,
            success_any: false,
        })
    }

    fn start_episode(&mut self) -> Result<TimeStep, EnvError> {
        let seed = episode_seed(self.base_seed, self.index, self.episode);
        self.ret = 0.0;
        self.len = 0;
        self.success_any = false;
        self.env.reset(seed)
    }

    /// Reset or step, timed (wall-clock and rendering on this thread).
    fn run(&mut self, action: Option<&[f64]>) -> Result<SlotStep, EnvError> {
        let (start, render0) = (Instant::now(), render_seconds_on_this_thread());
        let mut out = match action {
            None => SlotStep {
                ts: self.start_episode()?,
                final_obs: None,
                stats: None,
                env_seconds: 0.0,
                render_seconds: 0.0,
            },
            Some(a) => self.step_untimed(a)?,
        };
        out.env_seconds = start.elapsed().as_secs_f64();
        out.render_seconds = render_seconds_on_this_thread() - render0;
        Ok(out)
    }

    fn step_untimed(&mut self, action: &[f64]) -> Result<SlotStep, EnvError> {
        let ts = self.env.step(action)?;
        self.ret += ts.reward;
        self.len += 1;
        self.success_any |= ts.success == Some(true);
        let mut out = SlotStep {
            ts,
            final_obs: None,
            stats: None,
            env_seconds: 0.0,
            render_seconds: 0.0,
        };
        if !out.ts.done() {
            return Ok(out);
        }
        out.stats = Some(EpisodeStats {
            env_index: self.index,
            episode_return: self.ret,
            length: self.len,
            success: out.ts.success == Some(true),
            success_any: self.success_any,
        });
        self.episode += 1;
        let next = self.start_episode()?;
        out.final_obs = Some(std::mem::replace(&mut out.ts.obs, next.obs));
        Ok(out)
    }
}

/// Spins (bounded by [`SPIN`]) until `ready`; false if it is still not. After the first few
/// microseconds each round also yields, so that on a loaded machine the thread being waited
/// for (or anyone else) can take this core.
fn spin_until(ready: impl Fn() -> bool) -> bool {
    const PURE_SPIN: Duration = Duration::from_micros(5);
    let start = Instant::now();
    loop {
        if ready() {
            return true;
        }
        let waited = start.elapsed();
        if waited >= SPIN {
            return false;
        }
        if waited < PURE_SPIN {
            for _ in 0..32 {
                std::hint::spin_loop();
            }
        } else {
            std::thread::yield_now();
        }
    }
}

/// Waits for `ready`: a bounded spin, then parking. The waker sets its condition before it
/// reads `parked`, and the waiter sets `parked` before it rereads the condition (all SeqCst),
/// so a wake-up is never lost; `unpark` before `park` makes `park` return at once.
fn wait_until(parked: &AtomicBool, ready: impl Fn() -> bool) {
    if spin_until(&ready) {
        return;
    }
    parked.store(true, SeqCst);
    while !ready() {
        std::thread::park();
    }
    parked.store(false, SeqCst);
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A worker that panicked is reported through `dead`; its data is still consistent.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// A worker's inbox of `(env id, task)`, with its length readable without the lock.
#[derive(Default)]
struct Inbox {
    tasks: Mutex<Vec<(usize, Task)>>,
    queued: AtomicUsize,
    parked: AtomicBool,
}

/// What the caller and the workers share.
struct Shared {
    inboxes: Vec<Inbox>,
    done: Mutex<VecDeque<Done>>,
    /// `done.len()`, readable without the lock.
    done_count: AtomicUsize,
    /// Results the parked caller waits for: workers wake it only once there are that many.
    want: AtomicUsize,
    waiter_parked: AtomicBool,
    /// The caller's thread (a `VecEnv` is not `Send`, so it never changes).
    waiter: Thread,
    /// `t + 1` once worker `t` has died (panicked), else 0.
    dead: AtomicUsize,
    shutdown: AtomicBool,
}

impl Shared {
    fn finish(&self, done: Done) {
        let n = {
            let mut q = lock(&self.done);
            q.push_back(done);
            self.done_count.fetch_add(1, SeqCst) + 1
        };
        if self.waiter_parked.load(SeqCst) && n >= self.want.load(SeqCst) {
            self.waiter.unpark();
        }
    }
}

/// Marks the worker dead and wakes the caller if the worker unwinds, so that the caller
/// reports [`EnvError::WorkerDied`] instead of waiting forever.
struct DeathNotice<'a>(&'a Shared, usize);

impl Drop for DeathNotice<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.dead.store(self.1 + 1, SeqCst);
            self.0.waiter.unpark();
        }
    }
}

fn worker_loop(shared: &Shared, t: usize, first: usize, slots: &mut [Slot]) {
    let _notice = DeathNotice(shared, t);
    let inbox = &shared.inboxes[t];
    let mut batch = Vec::new();
    loop {
        wait_until(&inbox.parked, || {
            inbox.queued.load(SeqCst) > 0 || shared.shutdown.load(SeqCst)
        });
        if shared.shutdown.load(SeqCst) {
            return;
        }
        {
            let mut tasks = lock(&inbox.tasks);
            std::mem::swap(&mut *tasks, &mut batch);
            inbox.queued.store(0, SeqCst);
        }
        for (id, task) in batch.drain(..) {
            let slot = &mut slots[id - first];
            let result = match task {
                Task::Reset => slot.run(None),
                Task::Step(a) => slot.run(Some(&a)),
            };
            shared.finish((id, result));
        }
    }
}

/// Worker threads, each owning the envs `blocks[t]`.
struct Pool {
    shared: Arc<Shared>,
    handles: Vec<JoinHandle<()>>,
    blocks: Vec<std::ops::Range<usize>>,
    /// Worker of each env id (`usize::MAX` for envs on the caller's thread).
    owner: Vec<usize>,
}

impl Pool {
    /// Starts one worker per block; each builds its envs on its own thread. Returns the
    /// task spec (from the first block).
    fn start(
        factory: &EnvFactory,
        blocks: Vec<std::ops::Range<usize>>,
        num_envs: usize,
        base_seed: u64,
    ) -> Result<(Self, TaskSpec), EnvError> {
        let shared = Arc::new(Shared {
            inboxes: blocks.iter().map(|_| Inbox::default()).collect(),
            done: Mutex::new(VecDeque::with_capacity(num_envs)),
            done_count: AtomicUsize::new(0),
            want: AtomicUsize::new(0),
            waiter_parked: AtomicBool::new(false),
            waiter: std::thread::current(),
            dead: AtomicUsize::new(0),
            shutdown: AtomicBool::new(false),
        });
        let mut owner = vec![usize::MAX; num_envs];
        for (t, b) in blocks.iter().enumerate() {
            owner[b.clone()].fill(t);
        }
        let mut pool = Pool {
            shared: shared.clone(),
            handles: Vec::with_capacity(blocks.len()),
            blocks: blocks.clone(),
            owner,
        };
        let (spec_tx, spec_rx) = channel::<(usize, Result<TaskSpec, EnvError>)>();
        for (t, block) in blocks.into_iter().enumerate() {
            let (factory, shared, spec_tx) = (factory.clone(), shared.clone(), spec_tx.clone());
            let handle = std::thread::Builder::new()
                .name(format!("s2v-env-{t}"))
                .spawn(move || {
                    let first = block.start;
                    let built: Result<Vec<Slot>, EnvError> =
                        block.map(|i| Slot::new(&factory, i, base_seed)).collect();
                    let mut slots = match built {
                        Ok(slots) => {
                            let _ = spec_tx.send((t, Ok(slots[0].env.spec().clone())));
                            slots
                        }
                        Err(e) => {
                            let _ = spec_tx.send((t, Err(e)));
                            return;
                        }
                    };
                    drop(spec_tx);
                    worker_loop(&shared, t, first, &mut slots);
                })
                .map_err(|_| EnvError::WorkerDied(t))?;
            pool.handles.push(handle);
        }
        drop(spec_tx);
        let mut specs: Vec<Option<Result<TaskSpec, EnvError>>> =
            (0..pool.handles.len()).map(|_| None).collect();
        for (t, s) in spec_rx.iter() {
            specs[t] = Some(s);
        }
        let mut spec = None;
        for (t, s) in specs.into_iter().enumerate() {
            let s = s.ok_or(EnvError::WorkerDied(t))??;
            spec.get_or_insert(s);
        }
        Ok((pool, spec.expect("a pool has at least one worker")))
    }

    /// Queues tasks on the worker that owns each env.
    fn submit(&self, tasks: impl IntoIterator<Item = (usize, Task)>) {
        let mut per_worker: Vec<Vec<(usize, Task)>> = self.blocks.iter().map(|_| vec![]).collect();
        for (id, task) in tasks {
            per_worker[self.owner[id]].push((id, task));
        }
        for (t, tasks) in per_worker.into_iter().enumerate() {
            if tasks.is_empty() {
                continue;
            }
            let inbox = &self.shared.inboxes[t];
            {
                let mut q = lock(&inbox.tasks);
                inbox.queued.fetch_add(tasks.len(), SeqCst);
                q.extend(tasks);
            }
            if inbox.parked.load(SeqCst) {
                self.handles[t].thread().unpark();
            }
        }
    }

    /// The first `n` results to finish (in finishing order), waiting for them.
    fn take(&self, n: usize) -> Result<Vec<Done>, EnvError> {
        let s = &*self.shared;
        s.want.store(n, SeqCst);
        wait_until(&s.waiter_parked, || {
            s.done_count.load(SeqCst) >= n || s.dead.load(SeqCst) != 0
        });
        let mut q = lock(&s.done);
        if q.len() < n {
            return Err(EnvError::WorkerDied(s.dead.load(SeqCst).saturating_sub(1)));
        }
        s.done_count.fetch_sub(n, SeqCst);
        Ok(q.drain(..n).collect())
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        self.shared.shutdown.store(true, SeqCst);
        for h in &self.handles {
            h.thread().unpark();
        }
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

/// A batch of environments of one task. Not `Send`: some envs may live on the caller's thread.
pub struct VecEnv {
    spec: TaskSpec,
    num_envs: usize,
    /// Envs stepped on the caller's thread: ids `0..local.len()`.
    local: Vec<Slot>,
    pool: Option<Pool>,
    /// `Some(m)`: asynchronous mode returning `m` envs per call.
    batch_size: Option<usize>,
    /// Asynchronous, no workers: results not yet returned, in finishing order.
    ready: VecDeque<Done>,
    /// Asynchronous: the envs of the last returned batch, whose actions `step` takes.
    awaiting: Vec<usize>,
    /// Asynchronous, with workers: tasks submitted but not yet returned.
    in_flight: usize,
}

/// `n` envs in `k` contiguous blocks, sizes differing by at most one.
fn blocks(n: usize, k: usize) -> Vec<std::ops::Range<usize>> {
    let mut start = 0;
    (0..k)
        .map(|t| {
            let count = n / k + usize::from(t < n % k);
            start += count;
            start - count..start
        })
        .collect()
}

impl VecEnv {
    /// Builds `num_envs` environments stepped together on `num_threads` threads, the caller's
    /// among them (1 = all on the caller's thread, no worker).
    pub fn new(
        factory: EnvFactory,
        num_envs: usize,
        num_threads: usize,
        base_seed: u64,
    ) -> Result<Self, EnvError> {
        assert!(num_envs > 0, "a VecEnv needs at least one environment");
        let threads = num_threads.clamp(1, num_envs);
        let mut parts = blocks(num_envs, threads);
        let own = parts.remove(0);
        let local = own
            .map(|i| Slot::new(&factory, i, base_seed))
            .collect::<Result<Vec<_>, _>>()?;
        let spec = local[0].env.spec().clone();
        let pool = if parts.is_empty() {
            None
        } else {
            Some(Pool::start(&factory, parts, num_envs, base_seed)?.0)
        };
        Ok(Self::assemble_parts(spec, num_envs, local, pool, None))
    }

    /// Builds `num_envs` environments run asynchronously on `num_threads` worker threads
    /// (1 = on the caller's thread, no worker): `reset` and `step` return the first
    /// `batch_size` envs to finish. Each env's trajectory depends only on its own actions.
    pub fn new_async(
        factory: EnvFactory,
        num_envs: usize,
        batch_size: usize,
        num_threads: usize,
        base_seed: u64,
    ) -> Result<Self, EnvError> {
        assert!(num_envs > 0, "a VecEnv needs at least one environment");
        if batch_size == 0 || batch_size > num_envs {
            let spec = factory(0)?.spec().clone();
            return Err(EnvError::BadOption {
                task: spec.id,
                reason: format!(
                    "async batch size {batch_size} must be 1..={num_envs} (the number of envs)"
                ),
            });
        }
        let threads = num_threads.clamp(1, num_envs);
        if threads == 1 {
            let local = (0..num_envs)
                .map(|i| Slot::new(&factory, i, base_seed))
                .collect::<Result<Vec<_>, _>>()?;
            let spec = local[0].env.spec().clone();
            return Ok(Self::assemble_parts(
                spec,
                num_envs,
                local,
                None,
                Some(batch_size),
            ));
        }
        let (pool, spec) = Pool::start(&factory, blocks(num_envs, threads), num_envs, base_seed)?;
        Ok(Self::assemble_parts(
            spec,
            num_envs,
            Vec::new(),
            Some(pool),
            Some(batch_size),
        ))
    }

    fn assemble_parts(
        spec: TaskSpec,
        num_envs: usize,
        local: Vec<Slot>,
        pool: Option<Pool>,
        batch_size: Option<usize>,
    ) -> Self {
        Self {
            spec,
            num_envs,
            local,
            pool,
            batch_size,
            ready: VecDeque::new(),
            awaiting: Vec::new(),
            in_flight: 0,
        }
    }

    pub fn spec(&self) -> &TaskSpec {
        &self.spec
    }
    pub fn num_envs(&self) -> usize {
        self.num_envs
    }
    /// Rows per `reset`/`step` result: `num_envs`, or the async batch size.
    pub fn batch_size(&self) -> usize {
        self.batch_size.unwrap_or(self.num_envs)
    }
    /// Threads stepping envs (in synchronous mode the caller's is one of them).
    pub fn threads(&self) -> usize {
        let workers = self.pool.as_ref().map_or(0, |p| p.handles.len());
        workers + usize::from(!self.local.is_empty())
    }

    /// Resets every environment (episode counters continue; seeds stay unique). In
    /// asynchronous mode, waits for steps still running, then returns the first envs reset.
    pub fn reset(&mut self) -> Result<BatchStep, EnvError> {
        let Some(m) = self.batch_size else {
            let done = self.run_sync(None)?;
            return Ok(self.assemble(done));
        };
        self.ready.clear();
        let done = match &self.pool {
            None => {
                for (id, slot) in self.local.iter_mut().enumerate() {
                    self.ready.push_back((id, slot.run(None)));
                }
                self.ready.drain(..m).collect()
            }
            Some(pool) => {
                pool.take(self.in_flight)?;
                self.in_flight = self.num_envs;
                pool.submit((0..self.num_envs).map(|id| (id, Task::Reset)));
                let done = pool.take(m)?;
                self.in_flight -= m;
                done
            }
        };
        self.finish_async(done)
    }

    /// Steps with one row of `actions` per row of the last result: in synchronous mode every
    /// env (`[num_envs, action_dim]`), in asynchronous mode the envs of the last
    /// `BatchStep::env_ids`, in that order.
    pub fn step(&mut self, actions: &[f64]) -> Result<BatchStep, EnvError> {
        let dim = self.spec.action_dim;
        let rows = if self.batch_size.is_some() {
            if self.awaiting.is_empty() {
                return Err(EnvError::NotReset {
                    task: self.spec.id.clone(),
                });
            }
            self.awaiting.len()
        } else {
            self.num_envs
        };
        if actions.len() != rows * dim {
            return Err(EnvError::InvalidAction {
                task: self.spec.id.clone(),
                reason: format!(
                    "batch of {} numbers for {} envs x {} action dims",
                    actions.len(),
                    rows,
                    dim
                ),
            });
        }
        let Some(m) = self.batch_size else {
            let done = self.run_sync(Some(actions))?;
            return Ok(self.assemble(done));
        };
        let ids = std::mem::take(&mut self.awaiting);
        let pairs = ids.iter().zip(actions.chunks_exact(dim.max(1)));
        let done = match &self.pool {
            None => {
                for (&id, a) in pairs {
                    self.ready.push_back((id, self.local[id].run(Some(a))));
                }
                self.ready.drain(..m).collect()
            }
            Some(pool) => {
                pool.submit(pairs.map(|(&id, a)| (id, Task::Step(a.to_vec()))));
                self.in_flight += ids.len();
                let done = pool.take(m)?;
                self.in_flight -= m;
                done
            }
        };
        self.finish_async(done)
    }

    /// Resets (`None`) or steps every env: the workers' envs are queued first, then the caller
    /// runs its own block, then waits for the rest. Results in env order; the first error (by
    /// env) wins, after every env has finished.
    fn run_sync(&mut self, actions: Option<&[f64]>) -> Result<Vec<(usize, SlotStep)>, EnvError> {
        let (n_local, dim) = (self.local.len(), self.spec.action_dim);
        let row = |id: usize| actions.map(|a| &a[id * dim..(id + 1) * dim]);
        if let Some(pool) = &self.pool {
            pool.submit((n_local..self.num_envs).map(|id| {
                let task = row(id).map_or(Task::Reset, |a| Task::Step(a.to_vec()));
                (id, task)
            }));
        }
        let mut results: Vec<Option<Result<SlotStep, EnvError>>> =
            Vec::with_capacity(self.num_envs);
        for (id, slot) in self.local.iter_mut().enumerate() {
            results.push(Some(slot.run(row(id))));
        }
        results.resize_with(self.num_envs, || None);
        if let Some(pool) = &self.pool {
            for (id, r) in pool.take(self.num_envs - n_local)? {
                results[id] = Some(r);
            }
        }
        results
            .into_iter()
            .enumerate()
            .map(|(id, r)| Ok((id, r.ok_or(EnvError::WorkerDied(0))??)))
            .collect()
    }

    fn finish_async(&mut self, mut done: Vec<Done>) -> Result<BatchStep, EnvError> {
        done.sort_by_key(|(id, _)| *id);
        self.awaiting = done.iter().map(|(id, _)| *id).collect();
        let steps = done
            .into_iter()
            .map(|(id, r)| Ok((id, r?)))
            .collect::<Result<Vec<_>, EnvError>>()?;
        Ok(self.assemble(steps))
    }

    fn assemble(&self, steps: Vec<(usize, SlotStep)>) -> BatchStep {
        let n = steps.len();
        let mut batch = BatchStep {
            env_ids: Vec::with_capacity(n),
            states: Vec::with_capacity(n * self.spec.state_dim),
            pixels: None,
            rewards: Vec::with_capacity(n),
            terminated: Vec::with_capacity(n),
            truncated: Vec::with_capacity(n),
            success: Vec::with_capacity(n),
            final_obs: Vec::with_capacity(n),
            episodes: Vec::new(),
            env_seconds: 0.0,
            render_seconds: 0.0,
        };
        let mut pixels = Vec::new();
        for (id, s) in steps {
            batch.env_ids.push(id);
            batch
                .states
                .extend(s.ts.obs.state.iter().map(|&x| x as f32));
            if let Some(p) = s.ts.obs.pixels {
                pixels.push(p);
            }
            batch.rewards.push(s.ts.reward);
            batch.terminated.push(s.ts.terminated);
            batch.truncated.push(s.ts.truncated);
            batch.success.push(s.ts.success);
            batch.final_obs.push(s.final_obs);
            batch.episodes.extend(s.stats);
            batch.env_seconds += s.env_seconds;
            batch.render_seconds += s.render_seconds;
        }
        if pixels.len() == n {
            batch.pixels = Some(pixels);
        }
        batch
    }
}
