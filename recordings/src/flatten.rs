//! Numeric fields of recorded messages as named columns, for CSV export, node
//! replay comparison and identification. Column names follow the message
//! structure: `beam_state.position[3]`, `loads[aero].force[12]`,
//! `hub_loads[P1].thrust`, `diagnostics.metrics.newton_iterations`.

use prost::Message;
use schemas::v1;

/// Named numbers, in a stable order.
pub type Columns = Vec<(String, f64)>;

fn push_all(out: &mut Columns, name: &str, values: &[f64]) {
    for (i, v) in values.iter().enumerate() {
        out.push((format!("{name}[{i}]"), *v));
    }
}

/// Every number of an exchange.
pub fn exchange(prefix: &str, ex: &v1::Exchange, out: &mut Columns) {
    if let Some(b) = &ex.beam_state {
        let p = format!("{prefix}beam_state");
        push_all(out, &format!("{p}.position"), &b.position);
        push_all(out, &format!("{p}.orientation"), &b.orientation);
        push_all(out, &format!("{p}.velocity"), &b.velocity);
        push_all(out, &format!("{p}.acceleration"), &b.acceleration);
        push_all(out, &format!("{p}.angular_velocity"), &b.angular_velocity);
        push_all(
            out,
            &format!("{p}.angular_acceleration"),
            &b.angular_acceleration,
        );
    }
    for l in &ex.loads {
        let p = format!("{prefix}loads[{}]", l.source);
        push_all(out, &format!("{p}.force"), &l.force);
        push_all(out, &format!("{p}.moment"), &l.moment);
    }
    if let Some(v) = &ex.vorticity {
        for s in &v.surfaces {
            let p = format!("{prefix}vorticity[{}]", s.name);
            push_all(out, &format!("{p}.gamma"), &s.gamma);
            push_all(out, &format!("{p}.wake_gamma"), &s.wake_gamma);
        }
    }
    if let Some(pf) = &ex.particles {
        out.push((format!("{prefix}particles.count"), pf.count as f64));
        if let Some(b) = &pf.blades {
            push_all(out, &format!("{prefix}particles.blades.gamma"), &b.gamma);
        }
    }
    if let Some(h) = &ex.hub_loads {
        for hub in &h.hubs {
            let p = format!("{prefix}hub_loads[{}]", hub.name);
            push_all(out, &format!("{p}.force"), &hub.force);
            push_all(out, &format!("{p}.moment"), &hub.moment);
            for (name, v) in [
                ("thrust", hub.thrust),
                ("torque", hub.torque),
                ("side_force", hub.side_force),
                ("normal_force", hub.normal_force),
                ("pitch_moment", hub.pitch_moment),
                ("yaw_moment", hub.yaw_moment),
                ("rpm", hub.rpm),
                ("azimuth", hub.azimuth),
                ("advance_ratio", hub.advance_ratio),
            ] {
                out.push((format!("{p}.{name}"), v));
            }
        }
    }
}

/// Every number of a recorded message, by its schema name. `None` for a schema
/// without numeric content worth exporting (or one this version does not know).
pub fn message(schema: &str, data: &[u8]) -> Option<Result<Columns, prost::DecodeError>> {
    let mut out = Columns::new();
    let r = match schema {
        "slipstream.v1.StepReply" => v1::StepReply::decode(data).map(|r| {
            out.push(("step".into(), r.step as f64));
            if let Some(o) = &r.outputs {
                exchange("", o, &mut out);
            }
            if let Some(d) = &r.diagnostics {
                for (k, v) in &d.metrics {
                    out.push((format!("diagnostics.metrics.{k}"), *v));
                }
            }
        }),
        "slipstream.v1.StepRequest" => v1::StepRequest::decode(data).map(|r| {
            out.push(("step".into(), r.step as f64));
            out.push(("dt".into(), r.dt));
            if let Some(i) = &r.inputs {
                exchange("", i, &mut out);
            }
        }),
        "slipstream.v1.ConfigureReply" => v1::ConfigureReply::decode(data).map(|r| {
            if let Some(o) = &r.outputs {
                exchange("", o, &mut out);
            }
        }),
        _ => return None,
    };
    Some(r.map(|()| out))
}
