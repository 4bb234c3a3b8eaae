//! `maglev-plant contract`: the plant ↔ controller contract from the code itself
//! ([`maglev_shared::layout::contract`]), as Markdown (what docs/PROTOCOL.md embeds, checked by a
//! test) or JSON (to generate or check a client in another language).

use crate::cli::ContractArgs;
use crate::output::markdown::Table;
use anyhow::Result;
use maglev_shared::contract::RunId;
use maglev_shared::layout::{contract, Contract};

pub fn run(args: &ContractArgs) -> Result<()> {
    let c = contract(&RunId::new(&args.run_id)?);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&c)?);
    } else {
        print!("{}", markdown(&c));
    }
    Ok(())
}

/// The contract as docs/PROTOCOL.md shows it.
pub fn markdown(c: &Contract) -> String {
    let mut s = format!(
        "This is protocol version {}; its layout hash is `{}` (`MAX_MAGNETS` = {}). The services of run `{}`, \
         whose iceoryx2 files all carry the prefix `{}`:\n\n",
        c.protocol_version, c.layout_hash, c.max_magnets, c.run_id, c.iceoryx2_prefix
    );
    let mut t = Table::new(&[
        "channel",
        "service",
        "pattern",
        "direction",
        "payload",
        "history",
        "subscriber buffer",
        "safe overflow",
        "max publishers",
        "max subscribers",
    ])
    .left(5);
    for v in &c.services {
        t.row(vec![
            format!("`{}`", v.channel),
            format!("`{}`", v.service),
            v.pattern.into(),
            v.direction.into(),
            v.payload.map_or("—".into(), |p| format!("`{p}`")),
            v.history.map_or("—".into(), |h| h.to_string()),
            v.subscriber_buffer.map_or("—".into(), |b| b.to_string()),
            if v.safe_overflow { "yes" } else { "no" }.into(),
            v.max_publishers.to_string(),
            v.max_subscribers.to_string(),
        ]);
    }
    s += &t.render();
    s += "\n(For the event, publishers and subscribers are notifiers and listeners.)\n\nConstants:\n\n";
    let mut t = Table::new(&["name", "value"]);
    for (name, value) in &c.constants {
        let shown = if *value > u32::MAX as u64 {
            format!("0x{value:016x}")
        } else {
            value.to_string()
        };
        t.row(vec![format!("`{name}`"), shown]);
    }
    s += &t.render();
    s += &format!(
        "\nOver UDP (`--controller udp`), one message per datagram: the 24-byte `DatagramHeader`, \
         then the message's bytes as laid out below, the per-magnet arrays of `StateSample` and \
         `Command` cut after entry `magnets`. No datagram is longer than `MAX_DATAGRAM` ({} B); \
         a sample carries at most `MAX_UDP_MAGNETS` ({}) magnets over UDP.\n\n",
        maglev_shared::udp::MAX_DATAGRAM,
        maglev_shared::udp::MAX_UDP_MAGNETS
    );
    let mut t = Table::new(&[
        "kind",
        "code",
        "message",
        "direction",
        "bytes (4 magnets)",
        "bytes (16)",
        "bytes (max)",
    ])
    .left_columns(&[0, 2, 3]);
    for d in &c.datagrams {
        t.row(vec![
            format!("`{}`", d.kind),
            d.code.to_string(),
            format!("`{}`", d.payload),
            d.direction.into(),
            d.length_4.to_string(),
            d.length_16.to_string(),
            d.length_max.to_string(),
        ]);
    }
    s += &t.render();
    for l in &c.layouts {
        s += &format!(
            "\n`{}` (type name `{}`, {} B, alignment {}):\n\n",
            l.name, l.type_name, l.size, l.align
        );
        let mut t =
            Table::new(&["offset", "field", "type", "size", "meaning"]).left_columns(&[1, 2, 4]);
        for f in &l.fields {
            t.row(vec![
                f.offset.to_string(),
                format!("`{}`", f.name),
                format!("`{}`", f.ty),
                f.size.to_string(),
                f.meaning.into(),
            ]);
        }
        s += &t.render();
    }
    s
}
