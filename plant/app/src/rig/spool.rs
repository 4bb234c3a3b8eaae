//! Records written off the real-time thread: the time history, and the phases of every period.
//!
//! The loop copies each record's raw words ([`Record::words`], e.g. [`TimeRow::to_words`]) into
//! fixed chunks allocated and touched before the loop starts; a full chunk is handed to a writer
//! thread, which formats and writes its records and hands it back. The real-time thread never formats a number, never makes a
//! system call for the CSV, never allocates, and never touches a new page: a buffered file
//! writer on the loop would stall it for the whole flush, and its buffer's pages, touched for the
//! first time minutes into the run, read as memory growth.

use crate::output::timeseries::CsvRows;
use maglev_plant::observe::TimeRow;
use std::io;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

/// Chunk size (words) and count: 2 MB in circulation, seconds of rows at 1 kHz even when every
/// period is recorded, so the loop only waits for a disk that is seconds behind.
const CHUNK: usize = 16 * 1024;
const CHUNKS: usize = 16;

/// What the loop copies in: a fixed number of plain words per record.
pub trait Record {
    type Word: Copy + Default + Send + 'static;
    /// Appends the record's words.
    fn words(&self, out: &mut Vec<Self::Word>);
}

impl Record for TimeRow {
    type Word = f64;
    fn words(&self, out: &mut Vec<f64>) {
        self.to_words(out)
    }
}

/// The writer thread's end: what becomes of the records.
pub trait Drain: Send + 'static {
    type Record: Record;
    type Output: Send + 'static;
    /// Takes a chunk of whole records' words.
    fn drain(&mut self, words: &[<Self::Record as Record>::Word]) -> io::Result<()>;
    fn finish(self) -> io::Result<Self::Output>;
}

/// The words a drain takes.
type WordOf<D> = <<D as Drain>::Record as Record>::Word;

/// The time history's CSV: formatted on the writer thread, flushed at the end.
impl<W: io::Write + Send + 'static> Drain for CsvRows<W> {
    type Record = TimeRow;
    type Output = W;
    fn drain(&mut self, words: &[f64]) -> io::Result<()> {
        self.write_words(words)
    }
    fn finish(self) -> io::Result<W> {
        let mut out = self.into_inner();
        out.flush()?;
        Ok(out)
    }
}

pub struct Spool<D: Drain> {
    chunk: Vec<WordOf<D>>,
    to_writer: Option<SyncSender<Vec<WordOf<D>>>>,
    spares: Receiver<Vec<WordOf<D>>>,
    writer: Option<JoinHandle<io::Result<D::Output>>>,
    /// Words per row.
    row_words: usize,
    /// Times the loop had to wait for the writer to hand a chunk back.
    pub waits: u64,
}

fn touched_chunk<T: Copy + Default>() -> Vec<T> {
    let mut c = Vec::with_capacity(CHUNK);
    // Write every page now (a zeroed allocation may be left untouched by the kernel).
    c.resize(CHUNK, T::default());
    std::hint::black_box(&mut c);
    c.clear();
    c
}

impl<D: Drain> Spool<D> {
    /// A spool of records of `row_words` words each (e.g. [`TimeRow::word_count`]) into
    /// `drain`, written by a thread named `name`.
    pub fn new(mut drain: D, row_words: usize, name: &str) -> io::Result<Self> {
        assert!((1..=CHUNK).contains(&row_words), "a row fits a chunk");
        let (to_writer, chunks) = sync_channel::<Vec<WordOf<D>>>(CHUNKS);
        let (to_loop, spares) = sync_channel::<Vec<WordOf<D>>>(CHUNKS);
        for _ in 1..CHUNKS {
            to_loop.send(touched_chunk()).expect("fresh channel");
        }
        let writer = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || {
                maglev_shared::rt::lower_this_thread();
                for mut c in chunks {
                    drain.drain(&c)?;
                    c.clear();
                    // The loop may be gone (it failed): then the chunk is simply dropped.
                    let _ = to_loop.send(c);
                }
                drain.finish()
            })?;
        Ok(Self {
            chunk: touched_chunk(),
            to_writer: Some(to_writer),
            spares,
            writer: Some(writer),
            row_words,
            waits: 0,
        })
    }

    /// Copies a record in.
    pub fn push(&mut self, row: &D::Record) -> io::Result<()> {
        if self.chunk.len() + self.row_words > CHUNK {
            self.ship()?;
        }
        let before = self.chunk.len();
        row.words(&mut self.chunk);
        debug_assert_eq!(self.chunk.len() - before, self.row_words);
        Ok(())
    }

    /// Hands the current chunk to the writer and takes a spare (waiting only if none is back).
    fn ship(&mut self) -> io::Result<()> {
        let next = match self.spares.try_recv() {
            Ok(c) => c,
            Err(_) => {
                self.waits += 1;
                match self.spares.recv() {
                    Ok(c) => c,
                    Err(_) => return Err(self.writer_error()),
                }
            }
        };
        let full = std::mem::replace(&mut self.chunk, next);
        let sent = self.to_writer.as_ref().map(|tx| tx.send(full));
        match sent {
            Some(Ok(())) => Ok(()),
            _ => Err(self.writer_error()),
        }
    }

    /// Closes the channel and waits for the writer: the output, or why the writer stopped.
    fn join(&mut self) -> io::Result<D::Output> {
        self.to_writer = None;
        match self.writer.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(io::Error::other("the time-history writer panicked")),
            None => Err(io::Error::other("the time-history writer stopped")),
        }
    }

    /// The writer thread has stopped: its error, the reason the loop cannot go on recording.
    fn writer_error(&mut self) -> io::Error {
        self.join()
            .err()
            .unwrap_or_else(|| io::Error::other("the time-history writer stopped"))
    }

    /// Ships what is left, waits for the writer and returns its output.
    pub fn finish(mut self) -> io::Result<D::Output> {
        if !self.chunk.is_empty() {
            self.ship()?;
        }
        self.join()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use maglev_plant::guideway::Midspan;

    /// Collects the words.
    struct Words(Vec<f64>);
    impl Drain for Words {
        type Record = TimeRow;
        type Output = Vec<f64>;
        fn drain(&mut self, words: &[f64]) -> io::Result<()> {
            self.0.extend_from_slice(words);
            Ok(())
        }
        fn finish(self) -> io::Result<Vec<f64>> {
            Ok(self.0)
        }
    }

    fn row(i: u32) -> TimeRow {
        TimeRow {
            t_s: f64::from(i) * 0.5,
            spans: vec![Midspan::default(); 3],
            ..TimeRow::default()
        }
    }

    #[test]
    fn every_row_arrives_whole_and_in_order_across_chunks() {
        let n = TimeRow::word_count(3);
        let mut s = Spool::new(Words(Vec::new()), n, "test").unwrap();
        let mut expected = Vec::new();
        for i in 0..40_000u32 {
            s.push(&row(i)).unwrap();
            row(i).to_words(&mut expected);
        }
        assert!(
            expected.len() > 3 * CHUNK * CHUNKS,
            "spans many rounds of the chunks"
        );
        assert_eq!(s.finish().unwrap(), expected);
    }

    struct Failing;
    impl Drain for Failing {
        type Record = TimeRow;
        type Output = ();
        fn drain(&mut self, _: &[f64]) -> io::Result<()> {
            Err(io::Error::other("disk full"))
        }
        fn finish(self) -> io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn a_failing_disk_is_an_error_for_the_loop_not_lost_rows() {
        let mut s = Spool::new(Failing, TimeRow::word_count(3), "test").unwrap();
        let mut result = Ok(());
        for i in 0..(CHUNK * (CHUNKS + 2)) as u32 / 10 {
            result = s.push(&row(i));
            if result.is_err() {
                break;
            }
        }
        let err = result.err().or_else(|| s.finish().err()).expect("an error");
        assert!(err.to_string().contains("disk full"), "{err}");
    }
}
