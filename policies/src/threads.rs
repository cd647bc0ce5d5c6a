//! The trainer's process settings: its thread layout and its allocator.
//!
//! The trainer owns its threads (the rollout's shards and the update's
//! parts each run on a thread of their own), so candle's intra-op threads
//! must be off: with them, every matmul and large elementwise op of each of
//! our threads fans out over a pool of its own and the two fight for the
//! same two cores (measured: 3.7 k samples/s against 7.6 k with one intra-op
//! thread). candle reads its thread count only from `RAYON_NUM_THREADS` (or
//! `CANDLE_NUM_THREADS`), lazily.
//!
//! A PPO update allocates many tensors of a few hundred KiB to a few MiB and
//! frees them again. glibc serves allocations above its mmap threshold
//! (128 KiB at first) with fresh `mmap`s and returns freed heap tops to the
//! system, so the same memory was faulted in again and again: page faults
//! were ~17% of a social trainer's CPU time, and raising the thresholds made
//! it 1.4–1.6× faster. glibc reads them from `GLIBC_TUNABLES` at start-up.
//!
//! Setting a variable in a running process is `unsafe` (other threads may
//! read the environment), so the binary instead re-executes itself once,
//! before anything else runs, with the missing variables added: same
//! process id, same arguments; a variable the user set keeps their value.

/// The variable candle's CPU backend (and rayon) read their thread count from.
pub const CANDLE_THREADS_VAR: &str = "RAYON_NUM_THREADS";

/// The variable glibc reads its allocator settings from at start-up.
pub const MALLOC_VAR: &str = "GLIBC_TUNABLES";

/// The allocator settings: allocations up to 32 MiB (glibc's maximum) come
/// from the heap, and up to 256 MiB of freed heap is kept for reuse.
pub const MALLOC_TUNABLES: &str =
    "glibc.malloc.mmap_threshold=33554432:glibc.malloc.trim_threshold=268435456:glibc.malloc.top_pad=67108864";

/// Threads the machine offers this process (at least 1).
pub fn available() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Default thread count of the rollout and of the update: one per core (at
/// most 2, the shards and parts they split into by default), since the
/// trainer's threads do the work and candle's are off.
pub fn default_threads() -> usize {
    available().clamp(1, 2)
}

/// Runs `f` on every shard, the shards split into contiguous groups on
/// `threads` threads (the first group on the calling thread; one thread:
/// all in turn on the caller). The first error wins, in shard order.
pub fn for_each_shard<S: Send>(
    shards: &mut [S],
    threads: usize,
    f: impl Fn(&mut S) -> anyhow::Result<()> + Sync,
) -> anyhow::Result<()> {
    let threads = threads.clamp(1, shards.len().max(1));
    if threads == 1 {
        return shards.iter_mut().try_for_each(&f);
    }
    let per = shards.len().div_ceil(threads);
    let f = &f;
    std::thread::scope(|scope| {
        let mut groups = shards.chunks_mut(per);
        let first = groups.next();
        let handles: Vec<_> = groups
            .map(|g| scope.spawn(move || g.iter_mut().try_for_each(f)))
            .collect();
        let mut out = vec![first.map_or(Ok(()), |g| g.iter_mut().try_for_each(f))];
        for h in handles {
            out.push(
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a rollout thread panicked"))),
            );
        }
        out.into_iter().collect()
    })
}

/// Maps `f` over `items` on `jobs` worker threads taking the next item as
/// they finish one (a work queue, for jobs of uneven length), calling
/// `done(k, &result, finished)` as each finishes; results come back in item
/// order. The first error stops the workers from taking more items.
pub fn par_map<I: Sync, T: Send>(
    items: &[I],
    jobs: usize,
    f: impl Fn(&I) -> anyhow::Result<T> + Sync,
    done: impl Fn(usize, &T, usize) + Sync,
) -> anyhow::Result<Vec<T>> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let n = items.len();
    let next = AtomicUsize::new(0);
    let finished = Mutex::new(0usize);
    let failed = AtomicBool::new(false);
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    let work = || -> anyhow::Result<()> {
        loop {
            let k = next.fetch_add(1, Ordering::SeqCst);
            if k >= n || failed.load(Ordering::SeqCst) {
                return Ok(());
            }
            let r = f(&items[k]).inspect_err(|_| failed.store(true, Ordering::SeqCst))?;
            let mut fin = finished.lock().map_err(|_| anyhow::anyhow!("worker lock poisoned"))?;
            *fin += 1;
            done(k, &r, *fin);
            drop(fin);
            results.lock().map_err(|_| anyhow::anyhow!("worker lock poisoned"))?[k] = Some(r);
        }
    };
    std::thread::scope(|scope| -> anyhow::Result<()> {
        let handles: Vec<_> = (1..jobs.clamp(1, n.max(1))).map(|_| scope.spawn(work)).collect();
        let mut first = work();
        for h in handles {
            let r = h
                .join()
                .unwrap_or_else(|_| Err(anyhow::anyhow!("a worker thread panicked")));
            first = first.and(r);
        }
        first
    })?;
    results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("worker lock poisoned"))?
        .into_iter()
        .map(|r| r.ok_or_else(|| anyhow::anyhow!("an item was not processed")))
        .collect()
}

/// candle's intra-op thread count as its CPU backend will see it.
pub fn candle_threads() -> usize {
    candle_core::utils::get_num_threads()
}

/// The variables this process should run with that it does not have yet.
fn missing() -> Vec<(&'static str, &'static str)> {
    [(CANDLE_THREADS_VAR, "1"), (MALLOC_VAR, MALLOC_TUNABLES)]
        .into_iter()
        .filter(|(k, _)| std::env::var_os(k).is_none())
        .collect()
}

/// Makes sure candle runs single-threaded inside each of our threads and
/// the allocator keeps its memory: if either variable is unset, replaces
/// this process with itself with them added (Unix `exec`; returns only if
/// that fails, after a warning). Call first thing in `main`, before any
/// thread or candle op.
pub fn own_the_threads() {
    let vars = missing();
    if vars.is_empty() {
        return;
    }
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        let exe = match std::env::current_exe() {
            Ok(exe) => exe,
            Err(e) => {
                warn_slow(&e.to_string());
                return;
            }
        };
        let err = std::process::Command::new(exe)
            .args(std::env::args_os().skip(1))
            .envs(vars)
            .exec();
        warn_slow(&err.to_string());
    }
    #[cfg(not(unix))]
    warn_slow("re-executing is only implemented on Unix");
}

fn warn_slow(why: &str) {
    eprintln!(
        "warning: could not set up the trainer's process ({why}); set {CANDLE_THREADS_VAR}=1 \
         for full speed, or candle's own threads compete with the trainer's"
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_divide_the_cores() {
        let d = default_threads();
        assert!((1..=2).contains(&d));
        assert!(d <= available());
        // Both settings are named in the tunables glibc parses (key=value pairs).
        for pair in MALLOC_TUNABLES.split(':') {
            let (k, v) = pair.split_once('=').unwrap_or(("", ""));
            assert!(k.starts_with("glibc.malloc.") && v.parse::<u64>().is_ok(), "{pair}");
        }
    }

    #[test]
    fn par_map_keeps_item_order_and_reports_the_first_error() {
        let items: Vec<u64> = (0..37).collect();
        let seen = std::sync::Mutex::new(Vec::new());
        let out = par_map(&items, 3, |x| Ok(x * x), |k, _, f| seen.lock().unwrap().push((k, f))).unwrap();
        assert_eq!(out, items.iter().map(|x| x * x).collect::<Vec<_>>());
        // Every item was reported once, with the finished counts 1..=n.
        let mut seen = seen.into_inner().unwrap();
        seen.sort();
        assert_eq!(
            seen.iter().map(|s| s.0).collect::<Vec<_>>(),
            (0..37).collect::<Vec<_>>()
        );
        let mut counts: Vec<usize> = seen.iter().map(|s| s.1).collect();
        counts.sort();
        assert_eq!(counts, (1..=37).collect::<Vec<_>>());
        let err = par_map(
            &items,
            2,
            |x| if *x == 5 { anyhow::bail!("item {x}") } else { Ok(*x) },
            |_, _, _| {},
        )
        .unwrap_err();
        assert_eq!(err.to_string(), "item 5");
        assert!(par_map(&[] as &[u64], 2, |x| Ok(*x), |_, _, _| {}).unwrap().is_empty());
    }
}
