//! A small work queue: independent jobs spread over a number of threads, with a progress line
//! (redrawn on a terminal, a line per tenth in a log). Results come back in the jobs' order.
//! A stop signal ([`maglev_shared::rt::stop_requested`]) ends the queue: no job starts after
//! it, the jobs under way finish (one that stops early itself says so with
//! [`crate::ending::Interrupted`]), and the jobs not done come back as `None`.

use anyhow::Result;
use std::io::IsTerminal;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Runs `work` over `items` on `threads` threads, reporting progress; `None` for the items a
/// stop left undone.
pub fn parallel<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    label: &str,
    progress: bool,
    work: impl Fn(&T) -> Result<R> + Sync,
) -> Result<Vec<Option<R>>> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<R>>>> =
        Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|| loop {
                if maglev_shared::rt::stop_requested() {
                    break;
                }
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= items.len() {
                    break;
                }
                let r = work(&items[i]);
                results.lock().expect("no panics")[i] = Some(r);
                let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                // On a terminal one line redrawn; in a log a line per tenth.
                let tty = std::io::stderr().is_terminal();
                if progress && !tty && (d * 10 / items.len() != (d - 1) * 10 / items.len()) {
                    eprintln!("{label}: {d}/{}", items.len());
                }
                if progress && tty {
                    let width = 30;
                    let filled = width * d / items.len();
                    eprint!(
                        "\r{label:<30} [{}{}] {d}/{}",
                        "#".repeat(filled),
                        ".".repeat(width - filled),
                        items.len()
                    );
                }
            });
        }
    });
    if progress && std::io::stderr().is_terminal() {
        eprintln!();
    }
    results
        .into_inner()
        .expect("no panics")
        .into_iter()
        .map(|r| match r {
            None => Ok(None),
            Some(Err(e)) if e.is::<crate::ending::Interrupted>() => Ok(None),
            Some(r) => r.map(Some),
        })
        .collect()
}

/// Every result, if no item was left undone.
pub fn all_done<R>(results: Vec<Option<R>>) -> Option<Vec<R>> {
    results.into_iter().collect()
}
