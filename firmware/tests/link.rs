//! Serial framing of the link's messages: exact bytes, round trips, rejections.

use flocktune_firmware::link::{
    decode, encode, FrameReader, LinkError, HOST_SCRATCH, MAX_HOST_WIRE, MAX_ROBOT_WIRE,
};
use flocktune_shared::frame::{
    ControlFrame, ControlStatus, HostFrame, ObstacleFrame, RobotFrame, SenseFrame, StateFrame,
};
use flocktune_shared::update::{Mismatch, UpdateRefusal, UpdateReply, UpdateRequest};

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
    let mut scratch = vec![0u8; HOST_SCRATCH];
    let mut out = vec![0u8; MAX_HOST_WIRE];
    let n = encode(msg, &mut scratch, &mut out).unwrap();
    out[..n].to_vec()
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect::<Vec<_>>().join(" ")
}

fn sense_frame() -> HostFrame {
    HostFrame::Sense(sense())
}

fn control_frame() -> RobotFrame {
    RobotFrame::Control(control())
}

/// The exact bytes on the wire (see `docs/wire-format.md`; the CRC and
/// COBS worked out independently of this code, with Python's zlib).
#[test]
fn golden_bytes() {
    assert_eq!(hex(&wire(&sense_frame())), GOLDEN_SENSE);
    assert_eq!(hex(&wire(&control_frame())), GOLDEN_CONTROL);
    let chunk = HostFrame::Update {
        id: 5,
        request: UpdateRequest::Chunk { offset: 64, data: heapless::Vec::from_slice(&[1, 2, 3]).unwrap() },
    };
    assert_eq!(hex(&wire(&chunk)), "0d 01 05 01 40 03 01 02 03 5d 8d 57 d0 00");
    let rollback = RobotFrame::Update {
        id: 5,
        reply: UpdateReply::Refused(UpdateRefusal::Rollback { running: 2, offered: 1 }),
    };
    assert_eq!(hex(&wire(&rollback)), "0b 01 05 02 0b 02 01 08 88 13 51 00");
}

const GOLDEN_SENSE: &str = "01 03 07 02 01 03 80 3f 01 01 02 40 01 01 01 01 01 01 02 3f 01 01 01 01 01 01 01 01 01 03 c8 42 01 03 07 43 01 01 01 01 01 03 0c 42 01 03 0c c2 01 01 01 02 01 01 03 80 40 01 01 02 40 01 01 01 01 01 01 01 01 01 01 01 01 01 01 01 02 01 01 01 03 82 43 01 03 07 43 01 01 01 01 01 07 a0 41 a4 97 9c 2c 00";
const GOLDEN_CONTROL: &str = "01 02 07 01 03 c0 bf 01 03 10 40 01 01 01 01 01 06 01 eb cb d1 dd 00";

/// Each update message's variant on the wire: the numbering is part of the
/// format, so new variants go at the end (`docs/wire-format.md`).
#[test]
fn update_numbering_is_pinned() {
    let index = |bytes: &[u8]| bytes[0];
    let mut buf = [0u8; 80];
    let requests = [
        UpdateRequest::Begin { len: 1 },
        UpdateRequest::Chunk { offset: 0, data: heapless::Vec::new() },
        UpdateRequest::Status,
        UpdateRequest::Commit,
    ];
    for (i, r) in requests.iter().enumerate() {
        assert_eq!(index(postcard::to_slice(r, &mut buf).unwrap()), i as u8, "{r:?}");
    }
    let refusals = [
        UpdateRefusal::NotBegun,
        UpdateRefusal::TooLong { max: 1 },
        UpdateRefusal::OutOfOrder { expected: 1 },
        UpdateRefusal::Conflict { at: 1 },
        UpdateRefusal::Incomplete { received: 0, len: 1 },
        UpdateRefusal::NoKeys,
        UpdateRefusal::NotSigned,
        UpdateRefusal::UntrustedKey,
        UpdateRefusal::BadSignature,
        UpdateRefusal::InvalidBlob,
        UpdateRefusal::NotCertified,
        UpdateRefusal::Rollback { running: 1, offered: 1 },
        UpdateRefusal::Incompatible(Mismatch::Agents),
        UpdateRefusal::Flash,
    ];
    for (i, r) in refusals.iter().enumerate() {
        assert_eq!(index(postcard::to_slice(r, &mut buf).unwrap()), i as u8, "{r:?}");
    }
    let replies = [
        UpdateReply::Progress { received: 0, len: 0 },
        UpdateReply::Installed { slot: 0, sequence: 0 },
        UpdateReply::Refused(UpdateRefusal::Flash),
    ];
    for (i, r) in replies.iter().enumerate() {
        assert_eq!(index(postcard::to_slice(r, &mut buf).unwrap()), i as u8, "{r:?}");
    }
}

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
    let filtered = RobotFrame::Control(filtered);
    assert_eq!(hex(&wire(&filtered)), "01 02 07 01 03 c0 bf 01 03 10 40 01 01 01 02 06 06 01 59 b7 5c d9 00");
}

#[test]
fn round_trips_through_the_frame_reader() {
    let mut reader: FrameReader<MAX_HOST_WIRE> = FrameReader::new();
    let mut got = Vec::new();
    for b in wire(&sense_frame()).into_iter().chain(wire(&sense_frame())) {
        if let Some(frame) = reader.push(b) {
            got.push(decode::<HostFrame>(frame.unwrap()).unwrap());
        }
    }
    assert_eq!(got, [sense_frame(), sense_frame()]);
    let mut c = wire(&control_frame());
    let n = c.len() - 1;
    assert_eq!(decode::<RobotFrame>(&mut c[..n]).unwrap(), control_frame());
    assert!(wire(&control_frame()).len() <= MAX_ROBOT_WIRE);
}

#[test]
fn each_defect_is_refused() {
    let good = wire(&control_frame());
    let body = |b: &[u8]| b[..b.len() - 1].to_vec();
    let mut flipped = body(&good);
    flipped[5] ^= 0x01;
    assert_eq!(decode::<RobotFrame>(&mut flipped), Err(LinkError::BadCrc));
    assert_eq!(decode::<RobotFrame>(&mut [0x05, 1, 2]), Err(LinkError::Cobs));
    assert_eq!(decode::<RobotFrame>(&mut [0x03, 1, 2]), Err(LinkError::Truncated));
    // A well-framed sense frame is not a robot frame.
    assert_eq!(decode::<RobotFrame>(&mut body(&wire(&sense_frame()))), Err(LinkError::Malformed));
    // A frame longer than the reader's buffer is dropped up to its delimiter.
    let mut small: FrameReader<8> = FrameReader::new();
    let results: Vec<_> = good.iter().filter_map(|&b| small.push(b).map(|r| r.map(|f| f.len()))).collect();
    assert_eq!(results, [Err(LinkError::FrameTooLong)]);
}
