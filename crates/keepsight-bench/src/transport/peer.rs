//! Entry point of the subscriber process (`keepsight-bench-peer`): pin, receive until the
//! end marker, report.

use crate::transport::{
    PeerReport, PeerSpec, Receiver, TransportError, TransportKind, socket, zero_copy,
};
use keepsight_tuning::affinity;

/// Runs the subscriber side of one case and returns its report (printed as one JSON line
/// by the binary).
pub fn run_peer(spec: &PeerSpec) -> Result<PeerReport, TransportError> {
    let (pinned_core, pin_error) = match spec.core {
        Some(core) => match affinity::pin_to(core) {
            Ok(()) => (Some(core), None),
            Err(e) => (None, Some(format!("core {core}: {e}"))),
        },
        None => (None, None),
    };
    let mut rx = Receiver::new(spec.warmup);
    match spec.transport {
        TransportKind::ZeroCopy => zero_copy::serve(spec, &mut rx)?,
        TransportKind::Socket => socket::serve(spec, &mut rx)?,
    }
    Ok(rx.report(pinned_core, pin_error))
}
