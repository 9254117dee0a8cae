//! A robot's track handed to the auctioneer over the link (a robot on another host has no
//! file the auctioneer can read): the track file's bytes in a frame signed with the
//! robot's key, so only the robot itself can hand over its track, for this run.

use super::record::{Track, track_of};
use rata_proto::protocol::wire::{self, Header, Key, PROTOCOL_VERSION};

/// Body of the frame: the track file's bytes.
#[derive(serde::Serialize, serde::Deserialize)]
struct Handed {
    #[serde(with = "serde_bytes")]
    track: Vec<u8>,
}

/// Robot `robot`'s track file image, sealed for run `run`.
pub fn seal(run: u64, robot: u32, key: &Key, image: Vec<u8>) -> Vec<u8> {
    let header = Header {
        version: PROTOCOL_VERSION,
        run,
        sender: robot,
    };
    wire::encode(&Handed { track: image }, header, key)
}

/// The track robot `robot` handed over, if the frame is its, of run `run`, and whole.
pub fn open(run: u64, robot: u32, key: &Key, sealed: &[u8]) -> Result<Track, String> {
    let header = wire::header_for(sealed, run).map_err(|e| format!("{e:?}"))?;
    if header.sender != robot {
        return Err(format!("sent as robot {}", header.sender));
    }
    let handed: Handed = wire::open(sealed, key).map_err(|e| format!("{e:?}"))?;
    let track = track_of(&handed.track).ok_or("not a track")?;
    if track.header.robot != robot {
        return Err(format!("the track of robot {}", track.header.robot));
    }
    Ok(track)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::record::{Kind, Recorder, TrackHeader};
    use rata_proto::protocol::wire::RunSecret;

    #[test]
    fn only_the_robot_itself_can_hand_over_its_track_for_its_run() {
        let path = std::env::temp_dir().join(format!("rata-handover-{}.rec", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let header = TrackHeader {
            robot: 5,
            species: 0,
            pid: 77,
        };
        let mut rec = Recorder::to_file(&path, header, 16).unwrap();
        let now = std::time::Instant::now();
        let r = rec.record(Kind::Exit, now, now);
        rec.push(r);
        let image = rec.image().unwrap();
        std::fs::remove_file(&path).unwrap();
        let secret = RunSecret::random();
        let sealed = seal(9, 5, &secret.robot(5), image.clone());
        let track = open(9, 5, &secret.robot(5), &sealed).unwrap();
        assert_eq!((track.header, track.records.len()), (header, 1));
        // Another run, another robot's key, another sender, a flipped byte: refused.
        assert!(open(8, 5, &secret.robot(5), &sealed).is_err());
        assert!(open(9, 5, &secret.robot(6), &sealed).is_err());
        assert!(
            open(
                9,
                6,
                &secret.robot(6),
                &seal(9, 6, &secret.robot(6), image.clone())
            )
            .is_err()
        );
        let mut forged = sealed.clone();
        let mid = forged.len() / 2;
        forged[mid] ^= 1;
        assert!(open(9, 5, &secret.robot(5), &forged).is_err());
    }
}
