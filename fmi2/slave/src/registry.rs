//! The addresses of the instances and FMU states this library handed out. A pointer from the
//! master is compared with them before anything is read through it, so a pointer the FMU never
//! issued (an uninitialized `fmi2FMUstate`, another FMU's instance) or one it has already freed
//! is refused without being dereferenced.
//!
//! What stays best effort: a freed address that the allocator hands out again for a new instance
//! or state of the same model is that new object, and a call with it goes to that object; and a
//! master that frees an instance on one thread while calling it on another breaks the FMI
//! contract in a way no check can catch.

use std::any::TypeId;
use std::cell::Cell;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{LazyLock, Mutex, MutexGuard};

/// What a registered address is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handle {
    Instance,
    State,
}

type Key = (usize, TypeId, Handle);

static LIVE: LazyLock<Mutex<HashMap<usize, (TypeId, Handle)>>> =
    LazyLock::new(|| Mutex::new(HashMap::new()));
/// Counts withdrawals: a thread's cache of recently checked instances is valid while it has not
/// changed.
static WITHDRAWN: AtomicU64 = AtomicU64::new(0);

const RECENT: usize = 4;

thread_local! {
    /// The instances this thread found live most recently, with the withdrawal count then
    /// (every call checks its instance: this keeps the lock off the stepping path).
    static RECENTLY_LIVE: Cell<[Option<(Key, u64)>; RECENT]> = const { Cell::new([None; RECENT]) };
    static NEXT_SLOT: Cell<usize> = const { Cell::new(0) };
}

fn live() -> MutexGuard<'static, HashMap<usize, (TypeId, Handle)>> {
    // The map stays consistent whatever panicked while holding the lock: every change is one
    // insert or remove.
    LIVE.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Records an address handed to the master.
pub fn issue(address: usize, model: TypeId, kind: Handle) {
    live().insert(address, (model, kind));
}

/// Withdraws an address before its object is freed; false if it was not live (then nothing may
/// be freed).
pub fn withdraw(address: usize, model: TypeId, kind: Handle) -> bool {
    let mut map = live();
    if map.get(&address) != Some(&(model, kind)) {
        return false;
    }
    map.remove(&address);
    if map.is_empty() {
        // Give the table's memory back once nothing is live, so a library the master unloads
        // after freeing everything leaves no allocation behind.
        *map = HashMap::new();
    }
    WITHDRAWN.fetch_add(1, Ordering::AcqRel);
    true
}

/// Whether `address` is a live object of this kind and model.
pub fn is_live(address: usize, model: TypeId, kind: Handle) -> bool {
    let key = (address, model, kind);
    let epoch = WITHDRAWN.load(Ordering::Acquire);
    let cached = RECENTLY_LIVE.with(|recent| recent.get().contains(&Some((key, epoch))));
    if cached {
        return true;
    }
    if live().get(&address) != Some(&(model, kind)) {
        return false;
    }
    if kind == Handle::Instance {
        RECENTLY_LIVE.with(|recent| {
            let slot = NEXT_SLOT.with(|n| {
                let i = n.get();
                n.set((i + 1) % RECENT);
                i
            });
            let mut entries = recent.get();
            entries[slot] = Some((key, epoch));
            recent.set(entries);
        });
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    struct A;
    struct B;

    #[test]
    fn only_issued_live_addresses_of_the_right_model_and_kind_are_live() {
        let a = TypeId::of::<A>();
        let b = TypeId::of::<B>();
        let address = 0x1000_usize;
        assert!(!is_live(address, a, Handle::Instance));
        issue(address, a, Handle::Instance);
        assert!(is_live(address, a, Handle::Instance));
        assert!(is_live(address, a, Handle::Instance)); // from the cache
        assert!(!is_live(address, b, Handle::Instance));
        assert!(!is_live(address, a, Handle::State));
        assert!(!withdraw(address, b, Handle::Instance));
        assert!(withdraw(address, a, Handle::Instance));
        assert!(
            !is_live(address, a, Handle::Instance),
            "the cache outlived a withdrawal"
        );
        assert!(!withdraw(address, a, Handle::Instance), "withdrawn twice");
    }
}
