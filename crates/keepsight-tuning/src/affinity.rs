//! Pinning the calling thread to one CPU core (`sched_setaffinity`), and restoring the mask
//! it had before.

/// A thread's CPU mask, saved to be restored.
pub struct SavedMask(libc::cpu_set_t);

/// The calling thread's current CPU mask.
pub fn current() -> Option<SavedMask> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; sched_getaffinity fills it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    let rc =
        unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    (rc == 0).then_some(SavedMask(set))
}

/// The CPUs the calling thread may run on, in increasing order (empty if the mask cannot
/// be read).
pub fn allowed_cpus() -> Vec<usize> {
    current().map_or_else(Vec::new, |mask| {
        (0..libc::CPU_SETSIZE as usize)
            // SAFETY: CPU_ISSET reads within the set for an index below CPU_SETSIZE.
            .filter(|&c| unsafe { libc::CPU_ISSET(c, &mask.0) })
            .collect()
    })
}

/// The CPU a lockstep run's services share (`supervisor.lockstep_shared_cpu`): one of
/// `allowed`, chosen by `run_salt` (the supervisor's pid) so that runs started side by side
/// spread over the CPUs; `None` when there is nothing to choose from.
pub fn shared_cpu_for_run(allowed: &[usize], run_salt: u32) -> Option<usize> {
    (!allowed.is_empty()).then(|| allowed[run_salt as usize % allowed.len()])
}

/// Restores a mask saved by [`current`].
pub fn restore(mask: &SavedMask) -> std::io::Result<()> {
    // SAFETY: the mask came from sched_getaffinity.
    let rc = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mask.0) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Pins the calling thread (and the processes it spawns afterwards) to `core`.
pub fn pin_to(core: usize) -> std::io::Result<()> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET stays within its bounds for
    // core < CPU_SETSIZE, checked first.
    unsafe {
        if core >= libc::CPU_SETSIZE as usize {
            return Err(std::io::Error::from(std::io::ErrorKind::InvalidInput));
        }
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(core, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }
}

/// Whether this process may use SCHED_FIFO: tried on a short-lived thread.
pub fn fifo_permitted() -> std::io::Result<()> {
    std::thread::spawn(|| {
        let param = libc::sched_param { sched_priority: 1 };
        // SAFETY: changes only the calling (temporary) thread's policy.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    })
    .join()
    .unwrap_or_else(|_| Err(std::io::Error::other("probe thread panicked")))
}

/// The core the calling thread is running on right now.
pub fn running_on() -> Option<usize> {
    // SAFETY: sched_getcpu has no preconditions.
    let cpu = unsafe { libc::sched_getcpu() };
    usize::try_from(cpu).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shared_cpu_is_an_allowed_one_and_runs_spread_over_them() {
        assert_eq!(shared_cpu_for_run(&[], 7), None);
        let allowed = [2, 5];
        let picks: Vec<_> = (0..4)
            .filter_map(|s| shared_cpu_for_run(&allowed, s))
            .collect();
        assert_eq!(picks, vec![2, 5, 2, 5]);
    }

    #[test]
    fn the_allowed_cpus_follow_the_mask() {
        std::thread::spawn(|| {
            let all = allowed_cpus();
            assert!(!all.is_empty());
            assert!(all.windows(2).all(|w| w[0] < w[1]));
            pin_to(all[all.len() - 1]).unwrap();
            assert_eq!(allowed_cpus(), vec![all[all.len() - 1]]);
        })
        .join()
        .unwrap();
    }

    #[test]
    fn pins_and_restores_in_a_thread() {
        std::thread::spawn(|| {
            let saved = current().expect("mask readable");
            pin_to(0).expect("core 0 exists");
            assert_eq!(running_on(), Some(0));
            restore(&saved).unwrap();
            assert!(pin_to(100_000).is_err());
        })
        .join()
        .unwrap();
    }
}
