//! `LtdOutput::positions_monotone`, the certificate that lets the twin skip its own pass over
//! the record, equals the property computed afresh from the record: true for a run through a
//! curve, and whatever the record says for a train braked to a stand (whose couplers rebound,
//! so a vehicle may move back a little).

use ltd_core::integrator::default_dt_s;
use ltd_core::{
    simulate, BrakeCommand, BrakeEvent, BrakeSchedule, Consist, LtdOutput, Method, Section,
    SimOptions, SingleCurve, SpeedReference, Track,
};

fn monotone_afresh(out: &LtdOutput) -> bool {
    let n = out.n_vehicles;
    let p = &out.position_m;
    p.iter().all(|v| v.is_finite()) && (n..p.len()).all(|i| p[i] >= p[i - n])
}

#[test]
fn a_run_through_a_curve_is_certified() {
    let track = Track::single_curve(&SingleCurve {
        radius_m: 600.0,
        superelevation_m: 0.1,
        twist: 0.001,
        curve_length_m: 200.0,
        grade: 0.005,
        right_hand: true,
        tangent_length_m: 800.0,
    })
    .unwrap();
    let out = simulate(
        &Consist::paper_default(),
        &track,
        SpeedReference::Constant(20.0),
        &SimOptions::default(),
    )
    .unwrap();
    assert!(monotone_afresh(&out));
    assert!(out.positions_monotone);
}

#[test]
fn the_certificate_follows_the_record_of_a_stop() {
    // a long train stopped by an emergency application from 60 km/h: the record must say
    // exactly what the positions show, for the plain output and a dense one
    let consist = Consist::freight(30, 90e3, 15.74).unwrap();
    let straight = Track::from_sections(vec![Section::tangent(3000.0, 0.0)]).unwrap();
    let mut seen_back = false;
    for rate in [100.0, 1000.0] {
        let opts = SimOptions {
            stop_after_curve: false,
            t_end_s: Some(80.0),
            output_rate_hz: rate,
            brake_schedule: Some(BrakeSchedule::new(vec![BrakeEvent {
                time_s: 1.0,
                command: BrakeCommand::Emergency,
            }])),
            method: Method::Rkc {
                dt_s: default_dt_s(&consist, false).unwrap(),
            },
            ..Default::default()
        };
        let out = simulate(
            &consist,
            &straight,
            SpeedReference::Constant(60.0 / 3.6),
            &opts,
        )
        .unwrap();
        assert_eq!(out.positions_monotone, monotone_afresh(&out), "rate {rate}");
        seen_back |= !out.positions_monotone;
    }
    // the couplers' rebound at the stand moves a vehicle back: the certificate is withdrawn
    assert!(
        seen_back,
        "no vehicle moved back: the test no longer covers a false certificate"
    );
}
