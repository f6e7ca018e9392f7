//! The copying baseline: a Unix domain stream socket carrying serialized messages, as
//! socket-based middleware does. The publisher fills its message buffer, stamps, serializes
//! (copy 1) and writes (kernel copy 2); the subscriber reads (kernel copy 3) and
//! deserializes into an owned message (copy 4). Busy polling uses non-blocking sockets.

use crate::transport::pacer::{Next, Pacer, apply};
use crate::transport::spawn::PeerProcess;
use crate::transport::wire::{self, HEADER_BYTES, WireHeader};
use crate::transport::{
    Case, CaseOutcome, END_SEQ, PeerSpec, Receiver, TransportEnv, TransportError, fill_byte,
};
use keepsight_ipc::monotonic_ns;
use std::io::{ErrorKind, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::time::{Duration, Instant};

/// How long a blocking acknowledgement read waits before the publisher checks for resends.
const ACK_POLL: Duration = Duration::from_millis(50);

/// Publisher side of a socket case (this process); the subscriber is spawned.
pub fn drive(
    env: &TransportEnv,
    case: Case,
    spec: &PeerSpec,
) -> Result<CaseOutcome, TransportError> {
    let path = spec
        .socket
        .clone()
        .ok_or_else(|| TransportError::Peer("socket case without a socket path".into()))?;
    let _ = std::fs::remove_file(&path);
    let listener = UnixListener::bind(&path)
        .map_err(|e| TransportError::io(format!("bind {}", path.display()), e))?;
    let outcome = drive_on(&listener, env, case, spec);
    let _ = std::fs::remove_file(&path);
    outcome
}

fn drive_on(
    listener: &UnixListener,
    env: &TransportEnv,
    case: Case,
    spec: &PeerSpec,
) -> Result<CaseOutcome, TransportError> {
    let mut peer = PeerProcess::spawn(&env.peer_exe, spec)?;
    let mut stream = accept(listener, &mut peer)?;
    let busy = !case.wake.blocks();
    let io = |what: &'static str| move |e| TransportError::io(what, e);
    if busy {
        stream
            .set_nonblocking(true)
            .map_err(io("set non-blocking"))?;
    } else {
        stream
            .set_read_timeout(Some(ACK_POLL))
            .map_err(io("set read timeout"))?;
    }
    let mut message = vec![0u8; case.payload_bytes];
    let mut wire_buf = Vec::with_capacity(HEADER_BYTES + case.payload_bytes);
    let mut writer = stream.try_clone().map_err(io("clone socket"))?;
    let mut send = |seq: u64| -> Result<(), TransportError> {
        let len = if seq == END_SEQ { 0 } else { message.len() };
        message.fill(fill_byte(seq));
        let header = WireHeader {
            seq,
            send_time_ns: monotonic_ns(),
            payload_bytes: len as u64,
        };
        wire::serialize_into(&mut wire_buf, &header, &message[..len]);
        write_all(&mut writer, &wire_buf).map_err(io("write message"))
    };
    let mut pacer = Pacer::new(env.budget, Instant::now());
    apply(Next::Send(0), &mut pacer, &mut send)?;
    let mut ack = [0u8; 8];
    let mut filled = 0;
    loop {
        let complete = read_some(&mut stream, &mut ack, &mut filled).map_err(io("read ack"))?;
        let next = if complete {
            filled = 0;
            pacer.on_ack(u64::from_le_bytes(ack), Instant::now())
        } else {
            if busy {
                std::hint::spin_loop();
            }
            pacer.on_idle(Instant::now())
        };
        if apply(next, &mut pacer, &mut send)? {
            break;
        }
    }
    send(END_SEQ)?;
    let report = peer.finish(Duration::from_secs(10))?;
    Ok(CaseOutcome {
        case,
        peer: report,
        messages_per_s: pacer.messages_per_s(),
        measured: pacer.measured(),
        resends: pacer.resends(),
    })
}

fn accept(listener: &UnixListener, peer: &mut PeerProcess) -> Result<UnixStream, TransportError> {
    listener
        .set_nonblocking(true)
        .map_err(|e| TransportError::io("set listener non-blocking", e))?;
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        match listener.accept() {
            Ok((stream, _)) => {
                stream
                    .set_nonblocking(false)
                    .map_err(|e| TransportError::io("set blocking", e))?;
                return Ok(stream);
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                peer.check_alive()?;
                if Instant::now() > deadline {
                    return Err(TransportError::Peer("did not connect within 20 s".into()));
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            Err(e) => return Err(TransportError::io("accept", e)),
        }
    }
}

/// Reads into `buf[*filled..]`; returns whether `buf` is complete. A timeout or an empty
/// non-blocking socket returns `Ok(false)` with the partial progress kept in `filled`.
pub fn read_some(
    stream: &mut UnixStream,
    buf: &mut [u8],
    filled: &mut usize,
) -> std::io::Result<bool> {
    while *filled < buf.len() {
        match stream.read(&mut buf[*filled..]) {
            Ok(0) => return Err(ErrorKind::UnexpectedEof.into()),
            Ok(n) => *filled += n,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                return Ok(false);
            }
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(true)
}

/// Reads exactly `buf.len()` bytes. A blocking socket (with a read timeout) fails when the
/// timeout passes; a non-blocking one is spun on.
fn read_full(stream: &mut UnixStream, buf: &mut [u8], blocking: bool) -> std::io::Result<()> {
    let mut filled = 0;
    while !read_some(stream, buf, &mut filled)? {
        if blocking {
            return Err(ErrorKind::TimedOut.into());
        }
        std::hint::spin_loop();
    }
    Ok(())
}

/// Writes all of `buf`, spinning while a non-blocking socket is full.
pub fn write_all(stream: &mut UnixStream, mut buf: &[u8]) -> std::io::Result<()> {
    while !buf.is_empty() {
        match stream.write(buf) {
            Ok(0) => return Err(ErrorKind::WriteZero.into()),
            Ok(n) => buf = &buf[n..],
            Err(e) if e.kind() == ErrorKind::WouldBlock => std::hint::spin_loop(),
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// Subscriber side of a socket case (the `keepsight-bench-peer` process).
pub fn serve(spec: &PeerSpec, rx: &mut Receiver) -> Result<(), TransportError> {
    let path = spec
        .socket
        .as_deref()
        .ok_or_else(|| TransportError::Peer("socket peer needs --socket".into()))?;
    let mut stream = connect(path)?;
    let io = |what: &'static str| move |e| TransportError::io(what, e);
    let blocking = spec.wake.blocks();
    if !blocking {
        stream
            .set_nonblocking(true)
            .map_err(io("set non-blocking"))?;
    } else {
        stream
            .set_read_timeout(Some(spec.idle_timeout()))
            .map_err(io("set read timeout"))?;
    }
    let mut head = [0u8; HEADER_BYTES];
    let mut received = vec![0u8; spec.payload_bytes];
    let mut message = Vec::with_capacity(spec.payload_bytes);
    loop {
        read_full(&mut stream, &mut head, blocking).map_err(io("read header"))?;
        let header = WireHeader::from_bytes(&head);
        if header.seq == END_SEQ {
            return Ok(());
        }
        let len = usize::try_from(header.payload_bytes)
            .ok()
            .filter(|&l| l >= 1 && l <= spec.payload_bytes)
            .ok_or_else(|| TransportError::Peer(format!("bad length {}", header.payload_bytes)))?;
        read_full(&mut stream, &mut received[..len], blocking).map_err(io("read payload"))?;
        wire::deserialize_into(&mut message, &received[..len]);
        let received_ns = monotonic_ns();
        let ack = rx.on_message(
            header.seq,
            header.send_time_ns,
            received_ns,
            message[0],
            message[len - 1],
        );
        write_all(&mut stream, &ack.to_le_bytes()).map_err(io("write ack"))?;
    }
}

fn connect(path: &Path) -> Result<UnixStream, TransportError> {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        match UnixStream::connect(path) {
            Ok(s) => return Ok(s),
            Err(_) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(2)),
            Err(e) => return Err(TransportError::io(format!("connect {}", path.display()), e)),
        }
    }
}
