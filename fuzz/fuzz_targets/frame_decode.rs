//! Fuzzes the serial frame reader and decoders the firmware runs on its UART:
//! arbitrary bytes never panic, and every sense frame that decodes answers
//! with a finite command, through the safety filter, in a control frame
//! that encodes and decodes back to itself. (Update frames go to
//! `update_link`, which runs the whole robot.)
#![no_main]

use flocktune_firmware::control::safety::SafetyFilter;
use flocktune_firmware::link::hil::Responder;
use flocktune_firmware::link::{
    decode, decode_view, encode, FrameReader, HostView, MAX_HOST_WIRE, MAX_ROBOT_WIRE, ROBOT_SCRATCH,
};
use flocktune_shared::frame::{HostFrame, RobotFrame, SenseFrame};
use flocktune_shared::{FlockParams, Gains, RobotModel};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let robot = RobotModel { max_accel: Some(100.0), ..RobotModel::PAPER }.validate().unwrap();
    let law = flocktune_firmware::ControlLaw::new(
        FlockParams::PAPER.validate().unwrap(),
        Gains::paper(45).unwrap().validate().unwrap(),
        flocktune_firmware::TargetTerm::Linear,
    )
    .for_robot(robot);
    let filter = SafetyFilter::new(robot, 0.2, 1.0).unwrap();
    let mut responder: Responder<64, 8> = Responder::new(Some(law), Some(filter));
    let mut viewing: Responder<64, 8> = Responder::new(Some(law), Some(filter));
    // The input read as one sense frame's postcard bytes, without framing,
    // so arbitrary frames reach the controller and the safety filter.
    if let Ok(frame) = postcard::from_bytes::<SenseFrame>(data) {
        let reply = responder.respond(&frame);
        assert_eq!(reply.seq, frame.seq);
        assert!(reply.u.iter().all(|u| u.is_finite()), "{frame:?} -> {reply:?}");
    }
    let mut reader: FrameReader<MAX_HOST_WIRE> = FrameReader::new();
    for &b in data {
        let Some(received) = reader.push(b) else { continue };
        let Ok(received) = received else { continue };
        // The in-place reader (the controller-only image's) accepts and
        // refuses the same bytes, and its view answers the same, bit for bit.
        let mut copy = received.to_vec();
        let viewed = decode_view(&mut copy);
        let reply = match (decode::<HostFrame>(received), viewed) {
            (Ok(HostFrame::Sense(frame)), Ok(HostView::Sense(view))) => {
                assert!(!view.sends());
                let reply = responder.respond(&frame);
                let again = viewing.respond_view(&view);
                assert_eq!(reply.u.map(f32::to_bits), again.u.map(f32::to_bits));
                assert_eq!((reply.seq, reply.status), (again.seq, again.status));
                reply
            }
            (Ok(HostFrame::SenseSending(frame)), Ok(HostView::Sense(view))) => {
                assert!(view.sends());
                let reply = responder.respond(&frame);
                let again = viewing.respond_view(&view);
                assert_eq!(reply.u.map(f32::to_bits), again.u.map(f32::to_bits));
                assert_eq!((reply.seq, reply.status), (again.seq, again.status));
                reply
            }
            (Ok(HostFrame::Update { id, request }), Ok(HostView::Update { id: i, request: r })) => {
                assert_eq!((id, request), (i, r));
                continue;
            }
            (Err(e), Err(f)) => {
                assert_eq!(e, f);
                Responder::<64, 8>::bad_frame()
            }
            (whole, view) => panic!("decode {whole:?}, decode_view {view:?}"),
        };
        let (mut scratch, mut wire) = ([0u8; ROBOT_SCRATCH], [0u8; MAX_ROBOT_WIRE]);
        let n = encode(&RobotFrame::Control(reply), &mut scratch, &mut wire)
            .expect("a control frame always fits");
        let RobotFrame::Control(back) = decode(&mut wire[..n - 1]).expect("decodes back") else {
            panic!("a control frame decodes as one")
        };
        assert_eq!(back.seq, reply.seq);
        assert_eq!(back.status, reply.status);
        assert!(reply.u.iter().all(|u| u.is_finite()), "{reply:?}");
    }
});
