//! The auctioneer's decoders and state machine under AFL++: see `rata_core::fuzzing`.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        rata_core::fuzzing::auctioneer_target(data);
    });
}
