//! Framed reads and writes over a byte stream: the only code that touches sockets' bytes.
//!
//! [`FrameReader`] splits the stream into whole frames, refusing an oversized one from its
//! prefix alone (before buffering it). [`write_loop`] drains a connection's outgoing queue
//! into batches: frames queued together go out in one write, and a batch is cut short after an
//! `express` frame so that it is not held back behind more gathering.

use std::io;
use std::time::Duration;

use bytes::{Bytes, BytesMut};
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};

use crate::frame::{FrameError, PREFIX_LEN};
use crate::queue::Queue;

/// Largest batch gathered into one write.
pub(crate) const BATCH_BYTES: usize = 64 * 1024;

/// Why a connection ended.
#[derive(Debug, thiserror::Error)]
pub enum ConnectionError {
    #[error("i/o error: {0}")]
    Io(#[from] io::Error),
    #[error("bad frame: {0}")]
    Frame(#[from] FrameError),
    #[error("peer closed the connection in the middle of a frame")]
    TruncatedStream,
    #[error("peer stopped reading: a write made no progress for {0:?}")]
    WriteStalled(Duration),
}

/// A frame as it came off the wire: prefix and body, in one shared buffer.
#[derive(Debug, Clone)]
pub struct RawFrame(pub Bytes);

impl RawFrame {
    pub fn body(&self) -> Bytes {
        self.0.slice(PREFIX_LEN..)
    }
}

pub(crate) struct FrameReader<R> {
    stream: R,
    buf: BytesMut,
    max_frame: usize,
}

impl<R: AsyncRead + Unpin> FrameReader<R> {
    pub(crate) fn new(stream: R, max_frame: usize) -> Self {
        FrameReader {
            stream,
            buf: BytesMut::with_capacity(BATCH_BYTES),
            max_frame,
        }
    }

    /// The next frame; `None` at a clean end of stream (between frames).
    pub(crate) async fn read_frame(&mut self) -> Result<Option<RawFrame>, ConnectionError> {
        loop {
            if self.buf.len() >= PREFIX_LEN {
                let len = u32::from_le_bytes(self.buf[..PREFIX_LEN].try_into().expect("4 bytes"))
                    as usize;
                if len > self.max_frame {
                    return Err(FrameError::TooLarge {
                        len,
                        max: self.max_frame,
                    }
                    .into());
                }
                let total = PREFIX_LEN + len;
                if self.buf.len() >= total {
                    return Ok(Some(RawFrame(self.buf.split_to(total).freeze())));
                }
                self.buf.reserve(total - self.buf.len());
            } else if self.buf.capacity() - self.buf.len() < 1024 {
                self.buf.reserve(BATCH_BYTES);
            }
            if self.stream.read_buf(&mut self.buf).await? == 0 {
                return if self.buf.is_empty() {
                    Ok(None)
                } else {
                    Err(ConnectionError::TruncatedStream)
                };
            }
        }
    }
}

impl<R: AsyncRead + Unpin> FrameReader<R> {
    /// Reads and discards until the peer closes or `timeout` passes.
    pub(crate) async fn drain(&mut self, timeout: Duration) {
        let _ = tokio::time::timeout(timeout, async {
            let mut sink = [0u8; 4096];
            while matches!(self.stream.read(&mut sink).await, Ok(n) if n > 0) {}
        })
        .await;
    }
}

/// One outgoing frame and whether it asked to skip batching.
pub(crate) struct Outgoing {
    pub(crate) frame: Bytes,
    pub(crate) express: bool,
}

/// Writes the queue's frames to `stream` until the queue is closed and drained, or a write
/// fails or makes no progress for `write_timeout`.
pub(crate) async fn write_loop<W: AsyncWrite + Unpin>(
    mut stream: W,
    queue: &Queue<Outgoing>,
    write_timeout: Duration,
) -> Result<(), ConnectionError> {
    let mut items = Vec::with_capacity(256);
    let mut batch = BytesMut::with_capacity(BATCH_BYTES);
    while queue.pop_batch(&mut items, 1024).await {
        for item in items.drain(..) {
            if item.frame.len() >= BATCH_BYTES / 2 {
                // Big frames go out as they are, without a copy.
                flush(&mut stream, &mut batch, write_timeout).await?;
                timed_write(&mut stream, &item.frame, write_timeout).await?;
                continue;
            }
            batch.extend_from_slice(&item.frame);
            if item.express || batch.len() >= BATCH_BYTES {
                flush(&mut stream, &mut batch, write_timeout).await?;
            }
        }
        flush(&mut stream, &mut batch, write_timeout).await?;
    }
    stream.flush().await?;
    Ok(())
}

async fn flush<W: AsyncWrite + Unpin>(
    stream: &mut W,
    batch: &mut BytesMut,
    write_timeout: Duration,
) -> Result<(), ConnectionError> {
    if !batch.is_empty() {
        timed_write(stream, batch, write_timeout).await?;
        batch.clear();
    }
    Ok(())
}

async fn timed_write<W: AsyncWrite + Unpin>(
    stream: &mut W,
    bytes: &[u8],
    write_timeout: Duration,
) -> Result<(), ConnectionError> {
    match tokio::time::timeout(write_timeout, stream.write_all(bytes)).await {
        Ok(r) => Ok(r?),
        Err(_) => Err(ConnectionError::WriteStalled(write_timeout)),
    }
}
