//! The examples' global allocator: mimalloc instead of the system's (docs/DECISIONS.md,
//! "mimalloc"). burn allocates a fresh buffer for every tensor operation, and with glibc's
//! malloc a SAM run spent ~12% of its time allocating and freeing; with mimalloc the same run
//! takes ~20% less CPU time and gives bit-identical results. A binary of your own that depends on
//! `sam` can do the same with these two lines.

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;
