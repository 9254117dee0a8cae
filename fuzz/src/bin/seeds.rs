//! Writes the fuzzers' seeds into DIR/auctioneer and DIR/robot: the frames of a real
//! auction, each alone and signed, and the whole auction's reports (announcements) in order.
fn main() {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).expect("usage: seeds DIR"));
    let corpus = rata_core::fuzzing::corpus();
    for (target, from_auctioneer) in [("auctioneer", false), ("robot", true)] {
        let out = dir.join(target);
        std::fs::create_dir_all(&out).expect("seed directory");
        let mine: Vec<&Vec<u8>> = corpus
            .iter()
            .filter(|(a, _)| *a == from_auctioneer)
            .map(|(_, b)| b)
            .collect();
        for (k, body) in mine.iter().enumerate().take(64) {
            let input = rata_core::fuzzing::input(&[(true, k as u8, body)]);
            std::fs::write(out.join(format!("one-{k:03}")), input).expect("write a seed");
        }
        let all: Vec<(bool, u8, &[u8])> = mine
            .iter()
            .enumerate()
            .map(|(k, b)| (true, k as u8, b.as_slice()))
            .collect();
        std::fs::write(out.join("all"), rata_core::fuzzing::input(&all)).expect("write a seed");
    }
}
