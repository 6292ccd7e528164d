//! The bounded queue behind every hop: a connection's outgoing frames (router and client) and
//! each subscriber's, queryable's and get's incoming items.
//!
//! The producer picks the policy per item, as a Zenoh publisher picks its congestion control:
//! [`Queue::push_drop`] drops the oldest droppable item when full (and counts it),
//! [`Queue::push_block`] waits for room (with an optional deadline), and [`Queue::push_force`]
//! never drops — for control items (declarations, replies, finals) that must not be lost and
//! whose number the protocol bounds.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Duration;

use tokio::sync::Notify;

struct Slot<T> {
    item: T,
    droppable: bool,
}

struct State<T> {
    items: VecDeque<Slot<T>>,
    closed: bool,
}

pub(crate) struct Queue<T> {
    state: Mutex<State<T>>,
    capacity: usize,
    ready: Notify,
    space: Notify,
    /// Wakes producers blocked in [`Queue::push_block_sync`] (threads outside our runtime:
    /// the Zenoh backend's callbacks).
    space_sync: Condvar,
    dropped: AtomicU64,
}

/// Why a push did not enqueue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PushError {
    Closed,
    /// Still full when the block deadline passed.
    Timeout,
}

impl<T> Queue<T> {
    pub(crate) fn new(capacity: usize) -> Self {
        Queue {
            state: Mutex::new(State {
                items: VecDeque::with_capacity(capacity.min(1024)),
                closed: false,
            }),
            capacity: capacity.max(1),
            ready: Notify::new(),
            space: Notify::new(),
            space_sync: Condvar::new(),
            dropped: AtomicU64::new(0),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State<T>> {
        // A panic while holding this lock cannot leave the deque inconsistent.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Items dropped by [`Queue::push_drop`] so far.
    pub(crate) fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    pub(crate) fn len(&self) -> usize {
        self.lock().items.len()
    }

    /// Enqueues, dropping the oldest droppable item if full. Returns false if closed.
    pub(crate) fn push_drop(&self, item: T) -> bool {
        let mut st = self.lock();
        if st.closed {
            return false;
        }
        if st.items.len() >= self.capacity {
            if let Some(i) = st.items.iter().position(|s| s.droppable) {
                st.items.remove(i);
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
        self.enqueue(st, item, true);
        true
    }

    /// Enqueues regardless of capacity. Returns false if closed.
    pub(crate) fn push_force(&self, item: T) -> bool {
        let st = self.lock();
        if st.closed {
            return false;
        }
        self.enqueue(st, item, false);
        true
    }

    /// Enqueues once there is room, waiting at most `timeout` (forever if `None`).
    pub(crate) async fn push_block(
        &self,
        item: T,
        timeout: Option<Duration>,
    ) -> Result<(), PushError> {
        let deadline = timeout.map(|t| tokio::time::Instant::now() + t);
        let mut item = Some(item);
        loop {
            let notified = self.space.notified();
            tokio::pin!(notified);
            notified.as_mut().enable();
            {
                let st = self.lock();
                if st.closed {
                    return Err(PushError::Closed);
                }
                if st.items.len() < self.capacity {
                    self.enqueue(st, item.take().expect("item pushed once"), false);
                    return Ok(());
                }
            }
            match deadline {
                Some(d) => {
                    if tokio::time::timeout_at(d, notified).await.is_err() {
                        return Err(PushError::Timeout);
                    }
                }
                None => notified.await,
            }
        }
    }

    /// [`Queue::push_block`] for a plain thread: blocks the calling thread until there is
    /// room, at most `timeout`.
    #[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
    pub(crate) fn push_block_sync(&self, item: T, timeout: Duration) -> Result<(), PushError> {
        let deadline = std::time::Instant::now() + timeout;
        let mut st = self.lock();
        loop {
            if st.closed {
                return Err(PushError::Closed);
            }
            if st.items.len() < self.capacity {
                self.enqueue(st, item, false);
                return Ok(());
            }
            let now = std::time::Instant::now();
            if now >= deadline {
                return Err(PushError::Timeout);
            }
            st = self
                .space_sync
                .wait_timeout(st, deadline - now)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }

    fn enqueue(&self, mut st: std::sync::MutexGuard<'_, State<T>>, item: T, droppable: bool) {
        let was_empty = st.items.is_empty();
        st.items.push_back(Slot { item, droppable });
        drop(st);
        if was_empty {
            self.ready.notify_one();
        }
    }

    /// Moves up to `max` items into `out`, waiting for at least one. Returns false once the
    /// queue is closed and empty.
    pub(crate) async fn pop_batch(&self, out: &mut Vec<T>, max: usize) -> bool {
        loop {
            let notified = self.ready.notified();
            tokio::pin!(notified);
            notified.as_mut().enable();
            {
                let mut st = self.lock();
                if !st.items.is_empty() {
                    let n = st.items.len().min(max);
                    out.extend(st.items.drain(..n).map(|s| s.item));
                    drop(st);
                    self.space.notify_waiters();
                    self.space_sync.notify_all();
                    return true;
                }
                if st.closed {
                    return false;
                }
            }
            notified.await;
        }
    }

    /// The next item; `None` once closed and empty.
    pub(crate) async fn pop(&self) -> Option<T> {
        loop {
            let notified = self.ready.notified();
            tokio::pin!(notified);
            notified.as_mut().enable();
            if let Some(item) = self.try_pop() {
                return Some(item);
            }
            if self.lock().closed {
                return None;
            }
            notified.await;
        }
    }

    /// The next item if one is queued.
    pub(crate) fn try_pop(&self) -> Option<T> {
        let mut st = self.lock();
        let item = st.items.pop_front().map(|s| s.item);
        let more = !st.items.is_empty();
        drop(st);
        if item.is_some() {
            self.space.notify_waiters();
            self.space_sync.notify_all();
            if more {
                // Another consumer may be waiting on the same queue.
                self.ready.notify_one();
            }
        }
        item
    }

    /// Refuses further pushes; queued items can still be popped. Wakes everyone.
    pub(crate) fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_waiters();
        self.ready.notify_one();
        self.space.notify_waiters();
        self.space_sync.notify_all();
    }

    /// Throws away every queued item (a connection ended) and wakes blocked producers.
    pub(crate) fn clear(&self) {
        self.lock().items.clear();
        self.space.notify_waiters();
        self.space_sync.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn drop_policy_keeps_the_newest_and_counts() {
        let q = Queue::new(3);
        for i in 0..10 {
            q.push_drop(i);
        }
        assert_eq!(q.dropped(), 7);
        let mut out = Vec::new();
        q.pop_batch(&mut out, 100).await;
        assert_eq!(out, vec![7, 8, 9]);
    }

    #[tokio::test]
    async fn forced_items_are_never_dropped() {
        let q = Queue::new(2);
        q.push_force(100);
        q.push_drop(1);
        q.push_drop(2);
        q.push_drop(3);
        let mut out = Vec::new();
        q.pop_batch(&mut out, 100).await;
        assert_eq!(out, vec![100, 3]);
    }

    #[tokio::test]
    async fn block_waits_for_room_or_times_out() {
        let q = std::sync::Arc::new(Queue::new(1));
        q.push_drop(1);
        assert_eq!(
            q.push_block(2, Some(Duration::from_millis(20))).await,
            Err(PushError::Timeout)
        );
        let q2 = q.clone();
        let pusher = tokio::spawn(async move { q2.push_block(3, None).await });
        assert_eq!(q.pop().await, Some(1));
        pusher.await.unwrap().unwrap();
        assert_eq!(q.pop().await, Some(3));
        q.close();
        assert_eq!(q.pop().await, None);
        assert_eq!(q.push_block(4, None).await, Err(PushError::Closed));
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn sync_block_waits_for_room_or_times_out() {
        let q = std::sync::Arc::new(Queue::new(1));
        q.push_drop(1);
        assert_eq!(
            q.push_block_sync(2, Duration::from_millis(20)),
            Err(PushError::Timeout)
        );
        let q2 = q.clone();
        let pusher = std::thread::spawn(move || q2.push_block_sync(3, Duration::from_secs(10)));
        tokio::time::sleep(Duration::from_millis(20)).await;
        assert_eq!(q.pop().await, Some(1));
        pusher.join().unwrap().unwrap();
        assert_eq!(q.pop().await, Some(3));
        q.close();
        assert_eq!(
            q.push_block_sync(4, Duration::from_secs(1)),
            Err(PushError::Closed)
        );
    }
}
