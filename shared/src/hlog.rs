//! The interval log's histogram encoding: HdrHistogram's V2 compressed format, byte for byte what
//! `V2DeflateSerializer` writes, but through one deflate stream and buffers reused for the whole
//! run. (`V2DeflateSerializer` builds a fresh deflate compressor per histogram; five a second,
//! for hours, that churn is what grew a long run's resident memory.)

use flate2::{Compress, Compression, FlushCompress, Status};
use hdrhistogram::serialization::{Serializer, V2Serializer};
use hdrhistogram::{Counter, Histogram};
use std::io::{self, Write};

/// HdrHistogram's cookie of a V2 deflate-compressed histogram (`V2_COMPRESSED_COOKIE`).
const V2_COMPRESSED_COOKIE: u32 = 0x1c84_9304 | 0x10;

/// A V2 deflate serializer that allocates nothing once its buffers have reached their size.
pub struct ReusedDeflateSerializer {
    v2: V2Serializer,
    raw: Vec<u8>,
    compressed: Vec<u8>,
    deflate: Compress,
}

impl Default for ReusedDeflateSerializer {
    fn default() -> Self {
        Self {
            v2: V2Serializer::new(),
            raw: Vec::new(),
            compressed: Vec::new(),
            // zlib framing, as `ZlibEncoder` in hdrhistogram.
            deflate: Compress::new(Compression::default(), true),
        }
    }
}

impl Serializer for ReusedDeflateSerializer {
    type SerializeError = io::Error;

    fn serialize<T: Counter, W: Write>(
        &mut self,
        h: &Histogram<T>,
        writer: &mut W,
    ) -> io::Result<usize> {
        self.raw.clear();
        self.v2
            .serialize(h, &mut self.raw)
            .map_err(|e| io::Error::other(format!("{e:?}")))?;
        self.compressed.clear();
        self.compressed
            .extend_from_slice(&V2_COMPRESSED_COOKIE.to_be_bytes());
        self.compressed.extend_from_slice(&[0; 4]); // length, filled in below
        self.deflate.reset();
        loop {
            let consumed = self.deflate.total_in() as usize;
            if self.compressed.capacity() == self.compressed.len() {
                self.compressed.reserve(self.raw.len() / 2 + 64);
            }
            let status = self
                .deflate
                .compress_vec(
                    &self.raw[consumed..],
                    &mut self.compressed,
                    FlushCompress::Finish,
                )
                .map_err(io::Error::other)?;
            if status == Status::StreamEnd {
                break;
            }
        }
        let payload = (self.compressed.len() - 8) as u32;
        self.compressed[4..8].copy_from_slice(&payload.to_be_bytes());
        writer.write_all(&self.compressed)?;
        Ok(self.compressed.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hdrhistogram::serialization::{Deserializer, V2DeflateSerializer};

    fn sample_histogram(seed: u64) -> Histogram<u64> {
        let mut h = Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3).unwrap();
        let mut x = seed;
        for _ in 0..5000 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            h.record(1 + (x >> 40) % 2_000_000).unwrap();
        }
        h
    }

    #[test]
    fn writes_what_hdrhistograms_own_deflate_serializer_writes_and_reads_back() {
        let mut ours = ReusedDeflateSerializer::default();
        // Several histograms through the same stream: the reuse must not carry state over.
        for seed in 1..=4 {
            let h = sample_histogram(seed);
            let mut a = Vec::new();
            let mut b = Vec::new();
            ours.serialize(&h, &mut a).unwrap();
            V2DeflateSerializer::new().serialize(&h, &mut b).unwrap();
            assert_eq!(a, b, "seed {seed}: bytes differ from V2DeflateSerializer");
            let back: Histogram<u64> = Deserializer::new().deserialize(&mut &a[..]).unwrap();
            assert_eq!(back, h);
        }
    }
}
