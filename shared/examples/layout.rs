//! Prints the message layout (sizes and field offsets) and the layout hash, for docs/PROTOCOL.md.
use maglev_shared::contract::LAYOUT_HASH;
use maglev_shared::messages::*;
use std::mem::{offset_of, size_of};

fn main() {
    println!("layout hash {LAYOUT_HASH:016x}");
    println!("MagnetSample {} B", size_of::<MagnetSample>());
    println!("CarSample {} B", size_of::<CarSample>());
    println!(
        "StateSample {} B: seq {} t_sim_s {} sent_ns {} magnets {} car {} magnet {}",
        size_of::<StateSample>(),
        offset_of!(StateSample, seq),
        offset_of!(StateSample, t_sim_s),
        offset_of!(StateSample, sent_ns),
        offset_of!(StateSample, magnets),
        offset_of!(StateSample, car),
        offset_of!(StateSample, magnet)
    );
    println!(
        "Command {} B: answers_seq {} received_ns {} sent_ns {} magnets {} lateral_force_n {} yaw_moment_nm {} voltage_v {}",
        size_of::<Command>(),
        offset_of!(Command, answers_seq),
        offset_of!(Command, received_ns),
        offset_of!(Command, sent_ns),
        offset_of!(Command, magnets),
        offset_of!(Command, lateral_force_n),
        offset_of!(Command, yaw_moment_nm),
        offset_of!(Command, voltage_v)
    );
    println!("ControllerSetup {} B", size_of::<ControllerSetup>());
}
