//! Drives ethercrab's futures in the calling thread: its `PduTx`/`PduRx` are served from one
//! raw socket and one preallocated receive buffer, and futures are polled with a no-op waker
//! until they finish or a deadline passes. This replaces ethercrab's `tx_rx_task`, which
//! allocates on every poll (see NOTES.md, "EtherCAT without allocation").

use std::future::Future;
use std::io;
use std::pin::pin;
use std::task::{Context, Poll, Waker};
use std::time::{Duration, Instant};

use ethercrab::{PduRx, PduTx};

use super::raw_socket::RawSocket;

/// Largest Ethernet frame received (1500 bytes of payload, header, a VLAN tag).
const FRAME_BUFFER_BYTES: usize = 1536;

/// Longest single wait for a frame: futures are polled at least this often, so that
/// ethercrab's own timers (state-transition waits at start-up) are seen to expire.
const MAX_WAIT: Duration = Duration::from_millis(1);

/// The frames' way in and out of one MainDevice.
pub struct FrameIo {
    tx: PduTx<'static>,
    rx: PduRx<'static>,
    socket: RawSocket,
    buffer: [u8; FRAME_BUFFER_BYTES],
    /// The last error of the socket since [`FrameIo::take_socket_error`].
    socket_error: Option<io::ErrorKind>,
}

impl std::fmt::Debug for FrameIo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameIo")
            .field("socket", &self.socket)
            .field("socket_error", &self.socket_error)
            .finish_non_exhaustive()
    }
}

impl FrameIo {
    /// Frame I/O for the PDU loop halves `tx`/`rx` over `socket`.
    pub fn new(tx: PduTx<'static>, rx: PduRx<'static>, socket: RawSocket) -> FrameIo {
        FrameIo {
            tx,
            rx,
            socket,
            buffer: [0; FRAME_BUFFER_BYTES],
            socket_error: None,
        }
    }

    /// Polls `future` to completion, sending the frames it queues and handing back the
    /// replies; `None` when `deadline` passed first (the future is dropped, which releases
    /// its frames).
    pub fn drive<F: Future>(&mut self, future: F, deadline: Instant) -> Option<F::Output> {
        let mut future = pin!(future);
        let mut context = Context::from_waker(Waker::noop());
        loop {
            if let Poll::Ready(output) = future.as_mut().poll(&mut context) {
                return Some(output);
            }
            self.send_queued();
            let now = Instant::now();
            if now >= deadline {
                return None;
            }
            let wait = (deadline - now).min(MAX_WAIT);
            match self.socket.wait_readable(wait) {
                Ok(true) => self.receive_waiting(),
                Ok(false) => {}
                Err(error) => self.socket_error = Some(error.kind()),
            }
        }
    }

    /// The socket's last error since the previous call, if any.
    pub fn take_socket_error(&mut self) -> Option<io::ErrorKind> {
        self.socket_error.take()
    }

    /// Whether the link is down: the socket said so, or the interface has no carrier.
    pub fn link_down(&mut self) -> bool {
        let refused = self.take_socket_error() == Some(io::ErrorKind::NetworkDown);
        refused || self.socket.has_carrier() == Some(false)
    }

    fn send_queued(&mut self) {
        while let Some(frame) = self.tx.next_sendable_frame() {
            let socket = &self.socket;
            let mut error = None;
            let _ = frame.send_blocking(|bytes| {
                socket.send(bytes).map_err(|e| {
                    error = Some(e.kind());
                    ethercrab::error::Error::SendFrame
                })
            });
            if error.is_some() {
                self.socket_error = error;
                // Nothing more goes out this poll; the future's deadline decides.
                return;
            }
        }
    }

    fn receive_waiting(&mut self) {
        loop {
            match self.socket.receive(&mut self.buffer) {
                Ok(Some(length)) => {
                    // A late reply to a dropped frame, or a frame not ours: ignored.
                    let _ = self.rx.receive_frame(&self.buffer[..length]);
                }
                Ok(None) => return,
                Err(error) => {
                    self.socket_error = Some(error.kind());
                    return;
                }
            }
        }
    }
}
