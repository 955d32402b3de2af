//! Writing outputs atomically (in progress).
