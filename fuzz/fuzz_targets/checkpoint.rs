//! Checkpoint files: the first byte chooses the decoder (meta.json, SAM learner and collector
//! states, GAIL state, env snapshot, actor record), the rest is the file.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Some((&kind, file)) = data.split_first() else {
        return;
    };
    use sam_algos::fuzz::*;
    let decode = [
        checkpoint_meta,
        sam_learner_state,
        sam_collector_state,
        gail_state,
        run_state,
        actor_record,
    ];
    let _ = decode[usize::from(kind) % decode.len()](file);
});
