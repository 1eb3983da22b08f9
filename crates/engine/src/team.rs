//! A team of threads that stays awake through a step: the step's parallel stages are handed
//! to threads that spin between stages instead of sleeping, so a stage costs a cache-line
//! handshake (≈1 µs) instead of a cross-core wake-up (tens of µs on a virtual machine), which a
//! general work-stealing pool pays whenever its threads have gone idle for longer than a few
//! microseconds. Idle threads spin, then yield their core for up to [`SPIN`], then sleep on a
//! condition variable until the next stage.
//!
//! Which thread runs which piece of work is never part of the result: a stage is a list of
//! independent items, each claimed exactly once, that write disjoint outputs. A team thread
//! that is descheduled when a stage starts does not hold it up: the calling thread claims the
//! items itself, then closes the stage and waits only for the threads that joined it.

use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long an idle team thread spins for the next stage before it sleeps. Longer than the
/// serial parts of a step (a list rebuild of 10⁵ bodies, a sample), shorter than anything a
/// user would notice as a busy core after the run stops stepping.
pub const SPIN: Duration = Duration::from_millis(5);

/// The stage word: the stage's sequence number in the high 32 bits, the "closed" flag in bit
/// 31 and the number of team threads working on the stage in the low bits. One word, so that
/// joining an open stage and closing it are single compare-and-swaps.
const CLOSED: u64 = 1 << 31;
const COUNT: u64 = CLOSED - 1;

fn epoch(word: u64) -> u64 {
    word >> 32
}

/// The stage word opening the stage after `word`'s (numbers wrap after 2³² stages).
fn opened_after(word: u64) -> u64 {
    ((epoch(word) + 1) & 0xffff_ffff) << 32
}

/// The work of one stage as the team threads see it: a type-erased pointer to the caller's
/// closure, valid while the stage's word counts the thread in.
struct Job<'a> {
    task: &'a (dyn Fn(usize) + Sync),
}

struct Shared {
    stage: AtomicU64,
    job: AtomicPtr<Job<'static>>,
    /// Team threads asleep on `wake`, so that the caller only takes the lock when one is.
    sleepers: AtomicUsize,
    lock: Mutex<bool>,
    wake: Condvar,
    /// A team thread's task panicked during the current stage.
    panicked: AtomicUsize,
    /// The team is being dropped: spinning threads stop at once instead of after [`SPIN`].
    stopping: AtomicBool,
}

/// T − 1 threads that, with the calling thread, run the stages handed to
/// [`for_each`](Team::for_each). Dropping the team stops and joins its threads.
pub struct Team {
    shared: Arc<Shared>,
    threads: Vec<JoinHandle<()>>,
    /// Held while a stage runs, so that callers on different threads (clones of one world
    /// share its team) take turns.
    caller: Mutex<()>,
}

impl std::fmt::Debug for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Team")
            .field("threads", &self.threads())
            .finish()
    }
}

impl Team {
    /// A team of `threads` threads in all, the caller included (so `threads − 1` are started).
    pub fn new(threads: usize) -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            stage: AtomicU64::new(CLOSED),
            job: AtomicPtr::new(std::ptr::null_mut()),
            sleepers: AtomicUsize::new(0),
            lock: Mutex::new(false),
            wake: Condvar::new(),
            panicked: AtomicUsize::new(0),
            stopping: AtomicBool::new(false),
        });
        let mut team = Team {
            shared,
            threads: Vec::new(),
            caller: Mutex::new(()),
        };
        for k in 1..threads.max(1) {
            let shared = Arc::clone(&team.shared);
            let handle = std::thread::Builder::new()
                .name(format!("polydem-step-{k}"))
                .spawn(move || member(&shared, k))?;
            team.threads.push(handle);
        }
        Ok(team)
    }

    /// Threads in the team, the caller included.
    pub fn threads(&self) -> usize {
        self.threads.len() + 1
    }

    /// Run `work(&mut state, item)` for every item, each exactly once, on the team: the calling
    /// thread and whichever team threads join before the items run out. `init` makes each
    /// participating thread's scratch state. Returns when every item is done; a panic in any of
    /// them is raised here.
    ///
    /// Not reentrant: an item must not call `for_each` on the same team (the second call would
    /// wait for the first to finish).
    ///
    /// Thread t of T first takes the items of its own share, the t-th of T equal runs, in
    /// order, so that stage after stage the same thread works on the same bodies and pairs and
    /// finds them in its core's cache; then it takes what is left of the others' shares from
    /// the back, so that a thread the machine has slowed down costs its share only once.
    pub fn for_each<I, S>(
        &self,
        items: Vec<I>,
        init: impl Fn() -> S + Sync,
        work: impl Fn(&mut S, I) + Sync,
    ) where
        I: Send,
    {
        if self.threads.is_empty() || items.len() <= 1 {
            let mut state = init();
            for item in items {
                work(&mut state, item);
            }
            return;
        }
        let slots: Vec<Mutex<Option<I>>> = items.into_iter().map(|i| Mutex::new(Some(i))).collect();
        let (n, threads) = (slots.len(), self.threads());
        let task = |t: usize| {
            let (own, own_end) = (t * n / threads, (t + 1) * n / threads);
            let mut state = None;
            let others = (own_end..n).rev().chain((0..own).rev());
            for k in (own..own_end).chain(others) {
                let item = slots[k].lock().unwrap_or_else(|e| e.into_inner()).take();
                if let Some(item) = item {
                    work(state.get_or_insert_with(&init), item);
                }
            }
        };
        self.run(&task);
    }

    /// Open a stage running `task(t)` on every team thread t that joins it and on the caller
    /// (t = 0), then close it and wait for the threads that joined.
    fn run(&self, task: &(dyn Fn(usize) + Sync)) {
        let _turn = self.caller.lock().unwrap_or_else(|e| e.into_inner());
        let s = &self.shared;
        let job = Job { task };
        // SAFETY: the pointer is only dereferenced by team threads counted in the stage word,
        // and this function does not return (or unwind) before that count is back to zero
        // with the stage closed, so `job` and `task` outlive every use.
        let job_ptr = (&job as *const Job<'_>).cast::<Job<'static>>().cast_mut();
        s.job.store(job_ptr, Ordering::Release);
        s.panicked.store(0, Ordering::Relaxed);
        s.stage.store(
            opened_after(s.stage.load(Ordering::Relaxed)),
            Ordering::SeqCst,
        );
        if s.sleepers.load(Ordering::SeqCst) > 0 {
            let _guard = s.lock.lock().unwrap_or_else(|e| e.into_inner());
            s.wake.notify_all();
        }
        let close = CloseOnDrop(s);
        task(0);
        drop(close);
        if s.panicked.swap(0, Ordering::AcqRel) > 0 {
            panic!("a thread of the step's team panicked");
        }
    }
}

/// Closes the current stage and waits for the threads that joined it, also when the caller's
/// own share of the stage unwinds.
struct CloseOnDrop<'a>(&'a Shared);

impl Drop for CloseOnDrop<'_> {
    fn drop(&mut self) {
        let stage = &self.0.stage;
        let mut word = stage.fetch_or(CLOSED, Ordering::AcqRel) | CLOSED;
        let mut spins = 0u32;
        while word & COUNT != 0 {
            spins += 1;
            if spins < 1 << 12 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
            word = stage.load(Ordering::Acquire);
        }
        self.0.job.store(std::ptr::null_mut(), Ordering::Release);
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        let s = &self.shared;
        s.stopping.store(true, Ordering::Release);
        {
            let mut stop = s.lock.lock().unwrap_or_else(|e| e.into_inner());
            *stop = true;
            s.wake.notify_all();
        }
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// A team thread: wait for each new stage, join it while it is open, run its task, leave it.
fn member(s: &Shared, index: usize) {
    let mut seen = 0;
    loop {
        let Some(word) = wait_for_stage(s, seen) else {
            return;
        };
        seen = epoch(word);
        if !join(s, word) {
            continue;
        }
        let job = s.job.load(Ordering::Acquire);
        // SAFETY: joined, so the caller of `run` keeps the job alive until this thread leaves.
        let task = unsafe { (*job).task };
        if panic::catch_unwind(AssertUnwindSafe(|| task(index))).is_err() {
            s.panicked.fetch_add(1, Ordering::AcqRel);
        }
        s.stage.fetch_sub(1, Ordering::AcqRel);
    }
}

/// Count this thread into the open stage `word` announced, or return false if it is already
/// closed (the caller finished the items alone) or superseded.
fn join(s: &Shared, mut word: u64) -> bool {
    let e = epoch(word);
    loop {
        if epoch(word) != e || word & CLOSED != 0 {
            return false;
        }
        match s
            .stage
            .compare_exchange_weak(word, word + 1, Ordering::AcqRel, Ordering::Acquire)
        {
            Ok(_) => return true,
            Err(now) => word = now,
        }
    }
}

/// The stage word once a stage after `seen` has been announced: spin, then yield for up to
/// [`SPIN`], then sleep until woken. `None` when the team is being dropped.
fn wait_for_stage(s: &Shared, seen: u64) -> Option<u64> {
    let start = Instant::now();
    let mut spins = 0u32;
    loop {
        let word = s.stage.load(Ordering::Acquire);
        if epoch(word) != seen {
            return Some(word);
        }
        if s.stopping.load(Ordering::Acquire) {
            return None;
        }
        spins = spins.wrapping_add(1);
        if spins < 1 << 12 {
            std::hint::spin_loop();
        } else if start.elapsed() < SPIN {
            // Past the first microseconds, give the core to any other runnable thread (an
            // oversubscribed machine) while still answering within a system call.
            std::thread::yield_now();
        } else {
            break;
        }
    }
    let mut stop = s.lock.lock().unwrap_or_else(|e| e.into_inner());
    s.sleepers.fetch_add(1, Ordering::SeqCst);
    let word = loop {
        let word = s.stage.load(Ordering::SeqCst);
        if *stop || epoch(word) != seen {
            break word;
        }
        stop = s.wake.wait(stop).unwrap_or_else(|e| e.into_inner());
    };
    s.sleepers.fetch_sub(1, Ordering::SeqCst);
    (!*stop).then_some(word)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_runs_exactly_once_on_any_team() {
        for threads in 1..=4 {
            let team = Team::new(threads).expect("team");
            for n in [0, 1, 2, 7, 100] {
                let mut out = vec![0u32; n];
                let items: Vec<_> = out.iter_mut().enumerate().collect();
                team.for_each(items, || (), |_, (k, o)| *o += k as u32 + 1);
                assert_eq!(out, (1..=n as u32).collect::<Vec<_>>(), "{threads} threads");
            }
        }
    }

    #[test]
    fn stages_after_the_team_fell_asleep_still_run() {
        let team = Team::new(2).expect("team");
        std::thread::sleep(SPIN * 3);
        let sum = AtomicUsize::new(0);
        for _ in 0..3 {
            team.for_each(
                (0..64).collect(),
                || (),
                |_, k| {
                    sum.fetch_add(k, Ordering::Relaxed);
                },
            );
            std::thread::sleep(SPIN * 2);
        }
        assert_eq!(sum.into_inner(), 3 * 64 * 63 / 2);
    }

    #[test]
    fn callers_on_two_threads_take_turns_on_one_team() {
        let team = Team::new(2).expect("team");
        let totals: Vec<usize> = std::thread::scope(|scope| {
            let calls: Vec<_> = (0..2)
                .map(|c| {
                    let team = &team;
                    scope.spawn(move || {
                        let sum = AtomicUsize::new(0);
                        for _ in 0..200 {
                            team.for_each(
                                (0..50).collect(),
                                || (),
                                |_, k: usize| {
                                    sum.fetch_add(k + c, Ordering::Relaxed);
                                },
                            );
                        }
                        sum.into_inner()
                    })
                })
                .collect();
            calls
                .into_iter()
                .map(|h| h.join().expect("caller"))
                .collect()
        });
        assert_eq!(totals, [200 * 1225, 200 * (1225 + 50)]);
    }

    #[test]
    fn a_panic_in_a_stage_reaches_the_caller_and_the_team_goes_on() {
        let team = Team::new(3).expect("team");
        let r = panic::catch_unwind(AssertUnwindSafe(|| {
            team.for_each((0..64).collect(), || (), |_, k: usize| assert!(k != 40))
        }));
        assert!(r.is_err());
        let count = AtomicUsize::new(0);
        team.for_each(
            (0..64).collect(),
            || (),
            |_, _: usize| {
                count.fetch_add(1, Ordering::Relaxed);
            },
        );
        assert_eq!(count.into_inner(), 64);
    }
}
