//! Serial framing of the HIL messages: exact bytes, round trips, rejections.

use flocktune_firmware::link::{
    decode, encode, FrameReader, LinkError, MAX_CONTROL_WIRE, MAX_SENSE_WIRE, SENSE_SCRATCH,
};
use flocktune_shared::frame::{ControlFrame, ControlStatus, ObstacleFrame, SenseFrame, StateFrame};

fn sense() -> SenseFrame {
    SenseFrame {
        seq: 7,
        dimension: 2,
        own: StateFrame { q: [1.0, 2.0, 0.0], p: [0.5, 0.0, 0.0] },
        target: StateFrame { q: [100.0, 135.0, 0.0], p: [35.0, -35.0, 0.0] },
        neighbours: [StateFrame { q: [4.0, 2.0, 0.0], p: [0.0; 3] }].into_iter().collect(),
        obstacles: [ObstacleFrame::Sphere { centre: [260.0, 135.0, 0.0], radius: 20.0 }]
            .into_iter()
            .collect(),
    }
}

fn control() -> ControlFrame {
    ControlFrame {
        seq: 7,
        u: [-1.5, 2.25, 0.0],
        status: ControlStatus::Ok,
        dropped_neighbours: 0,
        dropped_obstacles: 1,
    }
}

fn wire<T: serde::Serialize>(msg: &T) -> Vec<u8> {
    let mut scratch = vec![0u8; SENSE_SCRATCH];
    let mut out = vec![0u8; MAX_SENSE_WIRE];
    let n = encode(msg, &mut scratch, &mut out).unwrap();
    out[..n].to_vec()
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect::<Vec<_>>().join(" ")
}

/// The exact bytes on the wire (see `docs/wire-format.md`).
#[test]
fn golden_bytes() {
    assert_eq!(hex(&wire(&sense())), GOLDEN_SENSE,);
    assert_eq!(hex(&wire(&control())), GOLDEN_CONTROL);
}

const GOLDEN_SENSE: &str = "03 07 02 01 03 80 3f 01 01 02 40 01 01 01 01 01 01 02 3f 01 01 01 01 01 01 01 01 01 03 c8 42 01 03 07 43 01 01 01 01 01 03 0c 42 01 03 0c c2 01 01 01 02 01 01 03 80 40 01 01 02 40 01 01 01 01 01 01 01 01 01 01 01 01 01 01 01 02 01 01 01 03 82 43 01 03 07 43 01 01 01 01 01 07 a0 41 48 8a d9 42 00";
const GOLDEN_CONTROL: &str = "02 07 01 03 c0 bf 01 03 10 40 01 01 01 01 01 06 01 03 71 85 f8 00";

/// Each status's varint on the wire: the numbering is part of the format,
/// so a new status goes at the end (`docs/wire-format.md`).
#[test]
fn status_numbering_is_pinned() {
    let all = [
        ControlStatus::Ok,
        ControlStatus::NonFiniteInput,
        ControlStatus::Overflow,
        ControlStatus::NoGains,
        ControlStatus::BadDimension,
        ControlStatus::BadFrame,
        ControlStatus::Filtered,
        ControlStatus::Braking,
    ];
    for (index, status) in all.into_iter().enumerate() {
        let mut buf = [0u8; 4];
        assert_eq!(postcard::to_slice(&status, &mut buf).unwrap(), [index as u8], "{status:?}");
    }
    // The golden control frame with the filter's status (CRC and COBS
    // worked out independently of this code).
    let filtered = ControlFrame { status: ControlStatus::Filtered, ..control() };
    assert_eq!(hex(&wire(&filtered)), "02 07 01 03 c0 bf 01 03 10 40 01 01 01 02 06 06 01 b1 0d 08 fc 00");
}

#[test]
fn round_trips_through_the_frame_reader() {
    let mut reader: FrameReader<MAX_SENSE_WIRE> = FrameReader::new();
    let mut got = Vec::new();
    for b in wire(&sense()).into_iter().chain(wire(&sense())) {
        if let Some(frame) = reader.push(b) {
            got.push(decode::<SenseFrame>(frame.unwrap()).unwrap());
        }
    }
    assert_eq!(got, [sense(), sense()]);
    let mut c = wire(&control());
    let n = c.len() - 1;
    assert_eq!(decode::<ControlFrame>(&mut c[..n]).unwrap(), control());
    assert!(wire(&control()).len() <= MAX_CONTROL_WIRE);
}

#[test]
fn each_defect_is_refused() {
    let good = wire(&control());
    let body = |b: &[u8]| b[..b.len() - 1].to_vec();
    let mut flipped = body(&good);
    flipped[5] ^= 0x01;
    assert_eq!(decode::<ControlFrame>(&mut flipped), Err(LinkError::BadCrc));
    assert_eq!(decode::<ControlFrame>(&mut [0x05, 1, 2]), Err(LinkError::Cobs));
    assert_eq!(decode::<ControlFrame>(&mut [0x03, 1, 2]), Err(LinkError::Truncated));
    // A well-framed sense frame is not a control frame.
    assert_eq!(decode::<ControlFrame>(&mut body(&wire(&sense()))), Err(LinkError::Malformed));
    // A frame longer than the reader's buffer is dropped up to its delimiter.
    let mut small: FrameReader<8> = FrameReader::new();
    let results: Vec<_> = good.iter().filter_map(|&b| small.push(b).map(|r| r.map(|f| f.len()))).collect();
    assert_eq!(results, [Err(LinkError::FrameTooLong)]);
}
