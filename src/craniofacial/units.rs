//! A study's independent units of work (matchings, skull matchings, one
//! template's transports, one fold's measures) run a few at a time.
//!
//! Each unit is itself parallel inside (grids, assembly, the factorisation),
//! but parts of it are not (a back-substitution, the line search's
//! bookkeeping): two units at once keep both cores of a small machine
//! busy. Workers take the next unit when they finish one, so at most
//! `workers` units — each up to about a gigabyte at phantom level 5 — are
//! in memory at once (a rayon `par_iter` over the units would let a thread
//! that waits inside one unit start another). The units are independent,
//! so the results do not depend on the number of workers.

use crate::error::Result;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// At most this many units at once, whatever the thread count: memory.
pub const MAX_WORKERS: usize = 4;

/// How many workers [`each`] runs for `n` units.
pub fn workers(n: usize) -> usize {
    rayon::current_num_threads().clamp(1, MAX_WORKERS).min(n)
}

/// `f(0), …, f(n − 1)` on up to min(threads, MAX_WORKERS) workers; the
/// results in index order. After a unit fails (or panics) no new one is
/// started — those running finish — and the error of the lowest failed
/// index is returned.
pub fn each<T: Send>(n: usize, f: impl Fn(usize) -> Result<T> + Sync) -> Result<Vec<T>> {
    let workers = workers(n);
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let slots: Vec<Mutex<Option<Result<T>>>> = (0..n).map(|_| Mutex::new(None)).collect();
    rayon::scope(|s| {
        for _ in 0..workers {
            s.spawn(|_| {
                // A unit that panics stops the others taking new units too.
                struct OnPanic<'a>(&'a AtomicBool);
                impl Drop for OnPanic<'_> {
                    fn drop(&mut self) {
                        if std::thread::panicking() {
                            self.0.store(true, Ordering::Relaxed);
                        }
                    }
                }
                let _guard = OnPanic(&failed);
                while !failed.load(Ordering::Relaxed) {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    let r = f(i);
                    if r.is_err() {
                        failed.store(true, Ordering::Relaxed);
                    }
                    *slots[i].lock().unwrap() = Some(r);
                }
            });
        }
    });
    let mut out = Vec::with_capacity(n);
    for slot in slots {
        match slot.into_inner().unwrap() {
            Some(Ok(v)) => out.push(v),
            Some(Err(e)) => return Err(e),
            // Not started after a failure: a later slot holds the error.
            None => {}
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;

    #[test]
    fn results_in_order_and_the_first_error() {
        let v = each(50, |i| Ok(i * i)).unwrap();
        assert_eq!(v, (0..50).map(|i| i * i).collect::<Vec<_>>());
        let e = each(50, |i| {
            if i == 7 {
                Err(Error::input("seven"))
            } else {
                Ok(i)
            }
        });
        assert!(e.unwrap_err().to_string().contains("seven"));
        assert!(each(0, |i| Ok(i)).unwrap().is_empty());
    }
}
