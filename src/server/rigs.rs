//! The characters clients uploaded (`POST /v1/rigs`), by content id, for `rig=ID` on
//! `POST /v1/gestures`.
//!
//! Bounded in count: at the limit the least recently stored (or re-uploaded) one is evicted, so
//! a busy service keeps working and a client whose id has gone gets a 404 `unknown_rig` and
//! uploads again. Only the parsed skeleton is kept (a few kilobytes even for a GLB of many
//! megabytes); the body size is bounded by the route. The store lives in memory: a restart
//! forgets it.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, PoisonError};

use crate::motion::character::Character;

/// Stored characters, oldest first.
#[derive(Debug)]
pub struct RigStore {
    capacity: usize,
    rigs: Mutex<VecDeque<(String, Arc<Character>)>>,
}

impl RigStore {
    /// An empty store holding at most `capacity` characters (at least one).
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            capacity,
            rigs: Mutex::new(VecDeque::with_capacity(capacity)),
        }
    }

    /// Stores `character` under `id` as the newest, evicting the oldest at the limit; returns
    /// how many were evicted (0 or 1). Storing an id again only makes it the newest.
    pub fn insert(&self, id: &str, character: Character) -> usize {
        // A panic elsewhere while holding the lock leaves the queue consistent (every
        // operation is a single push or remove), so a poisoned lock is still usable.
        let mut rigs = self.rigs.lock().unwrap_or_else(PoisonError::into_inner);
        let entry = match rigs.iter().position(|(k, _)| k == id) {
            Some(at) => rigs.remove(at).map(|(_, c)| c),
            None => None,
        }
        .unwrap_or_else(|| Arc::new(character));
        let mut evicted = 0;
        while rigs.len() >= self.capacity {
            rigs.pop_front();
            evicted += 1;
        }
        rigs.push_back((id.to_owned(), entry));
        evicted
    }

    /// The character stored under `id`.
    pub fn get(&self, id: &str) -> Option<Arc<Character>> {
        let rigs = self.rigs.lock().unwrap_or_else(PoisonError::into_inner);
        rigs.iter()
            .find(|(k, _)| k == id)
            .map(|(_, c)| Arc::clone(c))
    }

    /// How many are stored.
    pub fn len(&self) -> usize {
        self.rigs
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .len()
    }

    /// Whether none is stored.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn character() -> Character {
        Character::read(include_bytes!("../../db/rig.bvh")).unwrap()
    }

    #[test]
    fn the_oldest_is_evicted_at_the_limit_and_a_reupload_refreshes() {
        let store = RigStore::new(2);
        assert_eq!(store.insert("a", character()), 0);
        assert_eq!(store.insert("b", character()), 0);
        // "a" again becomes the newest, so "b" is the one to go.
        assert_eq!(store.insert("a", character()), 0);
        assert_eq!(store.insert("c", character()), 1);
        assert!(store.get("b").is_none());
        assert!(store.get("a").is_some() && store.get("c").is_some());
        assert_eq!(store.len(), 2);
    }
}
