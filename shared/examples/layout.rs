//! Prints the layout hash and every message's size and field offsets (`maglev-plant contract`
//! prints the whole contract, services included).
use maglev_shared::layout::layouts;
use maglev_shared::layout::LAYOUT_HASH;

fn main() {
    println!("layout hash {LAYOUT_HASH:016x}");
    for l in layouts() {
        let fields: Vec<String> = l
            .fields
            .iter()
            .map(|f| format!("{} {}", f.name, f.offset))
            .collect();
        println!("{} {} B: {}", l.name, l.size, fields.join(", "));
    }
}
