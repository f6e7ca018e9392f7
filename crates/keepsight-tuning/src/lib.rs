//! Operating-system tuning for latency that `keepsight run` and `keepsight bench` apply on
//! request: CPU pinning and the SCHED_FIFO probe ([`affinity`]), and a limit on how deeply
//! idle CPUs may sleep ([`cpu_latency`]).

pub mod affinity;
pub mod cpu_latency;
