//! The study's document as text: the table of the two factors, the
//! correlations and the flow, per case, and the conclusions computed from
//! the numbers (README.md of validation/results/md-haff). Front ends print
//! or write it; they hold no physics of their own.

use super::analysis::{CaseResult, Quantity};
use super::MdCoolingDocument;
use std::fmt::Write;

/// `value ± stat ± sys` with `digits` decimals.
pub fn fmt_quantity(q: &Quantity, digits: usize) -> String {
    format!(
        "{:.*} ± {:.*} ± {:.*}",
        digits, q.value, digits, q.stat, digits, q.sys
    )
}

/// The relative deviation of a factor from 1 in per cent with its total
/// error, e.g. `−2.0 ± 0.3 %`.
pub fn percent(q: &Quantity) -> String {
    format!(
        "{:+.2} ± {:.2} %",
        100.0 * (q.value - 1.0),
        100.0 * q.total()
    )
}

/// One line per case naming the deviation of A from Enskog by its factors
/// and measured cause (the `md` summary's wording).
pub fn cause_line(c: &CaseResult) -> String {
    let k = &c.cooling;
    let contact = match (&k.frequency_dynamic, &k.contact) {
        (Some(dy), Some(ct)) => format!(
            "; dynamic frequency (ω/ω_E(χ_eq)) {} = approaching pairs at contact {} × their approach speed {} (against chaos)",
            percent(dy),
            percent(&ct.density),
            percent(&ct.flux)
        ),
        _ => String::new(),
    };
    let line = format!(
        "A/A_Enskog(a2 = {:.4}) − 1 = {}: collision frequency {} (χ), loss per collision {} \
         (⟨(g·σ̂)²⟩_coll/4T = {:.4} against the chaotic {:.4}); pre-collision ⟨v1·v2⟩_coll/T = \
         {:.3} ± {:.3} against the chaotic {:.3}; flow modes hold f = {:.4} ± {:.4} of the kinetic \
         energy, (1 − f)^(3/2) = {:.4}, residual {}",
        k.a2.value,
        percent(&k.ratio),
        percent(&k.frequency),
        percent(&k.loss),
        k.normal_speed2.value,
        super::analysis::chaotic_normal_speed2(k.a2.value),
        k.pair_dot.value,
        k.pair_dot.total(),
        k.pair_dot_chaos,
        k.flow.value,
        k.flow.total(),
        k.flow_prediction,
        percent(&k.residual),
    );
    line + &contact
}

fn pull(q: &Quantity, reference: f64) -> f64 {
    (q.value - reference) / q.total().max(f64::MIN_POSITIVE)
}

/// The markdown document (README.md): what was run, the table, the
/// relaxation, and the conclusions with their significance.
/// `scope` (e.g. [`super::Preset::scope`]) follows the title.
pub fn markdown(doc: &MdCoolingDocument, title: &str, command: &str, scope: &str) -> String {
    let mut s = String::new();
    let p = &doc.spec.protocol;
    let _ = writeln!(s, "# {title}\n");
    if !scope.is_empty() {
        let _ = writeln!(s, "**Scope.** {scope}\n");
    }
    let _ = writeln!(
        s,
        "Regenerate: `{command}` (seed {}). Event-driven MD of inelastic hard disks (d = 2) and \
         spheres (d = 3), σ = 2, m = 1, periodic box, constant r, no TC model. Each replica: \
         random sequential addition with Maxwellian velocities, {} elastic collisions per \
         particle (the relaxation is measured, below), then dissipation on, {} cooling \
         collisions per particle; the uniform start (`uni`) is `granular md`'s (velocities \
         uniform in [−1, 1]^d, dissipation from t = 0). Window τ ∈ [{}, {}] collisions per \
         particle after the switch; errors are `value ± stat ± sys`: stat the delete-one-group \
         jackknife over {} groups of replicas, sys the shift when the window starts at τ = {} \
         instead (the a2 transient).\n",
        p.seed,
        p.elastic_collisions,
        p.cooling_collisions,
        p.window.0,
        p.window.1,
        p.groups,
        p.window_late_start,
    );
    let _ = writeln!(
        s,
        "**The decomposition** (exact identities of the measured sums): A = −Δln T/Δs \
         (s = ∫√T dt) = (ζ/ω)·(ω/√T), so A/A_E = **F_ω** · **F_loss** with F_ω = \
         (ω/√T)/(c_d nχσ^(d−1)(1 − a2/16)) the collision frequency against Enskog's χ \
         (Henderson d = 2, Carnahan–Starling d = 3; c_d = 2√π, 4√π) and F_loss = \
         (ζ/ω)/((1 − r²)(1 + 3a2/16)/(d(1 − a2/16))) the loss per collision against molecular \
         chaos, a2 the *measured* one (docs/CONVENTIONS.md). F_loss = ⟨(g·σ̂)²⟩_coll/4T over its \
         chaotic value (1 + 3a2/16)/(1 − a2/16). F_ω splits into χ_eq/χ_E (the elastic phase's \
         own χ: equation of state at this N) and the dynamic rest. ⟨v1·v2⟩_coll/T is measured on \
         the approaching pairs of the contact shell [σ, σ + {}σ) weighted by their normal \
         speed (chaotic value −(1 − a2/4)/2; its sys includes the shell's bias of \
         ⟨(g·σ̂)²⟩ against the exact collision counters). f is the kinetic energy in the flow \
         modes k ≤ {}·k⊥ (always the lowest shell k = 2π/L) above equipartition, as a fraction \
         of the total; a flow f predicts A/A_E = (1 − f)^(3/2) and ⟨v1·v2⟩_coll/T = \
         −(1 − f)(1 − a2/4)/2 + d·f; the residual is A/(A_E(1 − f)^(3/2)). K⊥ is the \
         transverse energy of the lowest shell over its equipartition value. L_c = 2π/k⊥ of the \
         shear mode from linearised hydrodynamics (`theory::shear_critical_length`, van \
         Noije–Ernst a2, kinetic viscosity only: L_c is ≈ 10 % too small at η = 0.1). The \
         particle number is clamped to [{}, {}], so L/L_c is the actual one.\n",
        p.contact_width, p.flow_band, p.min_particles, p.max_particles,
    );
    let _ = writeln!(s, "## The two factors\n");
    let _ = writeln!(
        s,
        "| case | N | L/L_c | replicas | a2 | A/A_E | F_ω | χ_eq/χ_E | F_loss | ⟨(g·σ̂)²⟩/4T | \
         chaos | residual |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for c in &doc.cases {
        let k = &c.cooling;
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {}{} | {} | {} | {} | {} | {} | {} | {:.4} | {} |",
            c.name,
            c.particles,
            c.box_over_lc,
            c.replicas,
            if c.collapsed > 0 {
                format!(" ({} collapsed)", c.collapsed)
            } else {
                String::new()
            },
            fmt_quantity(&k.a2, 4),
            fmt_quantity(&k.ratio, 4),
            fmt_quantity(&k.frequency, 4),
            k.frequency_static
                .map(|q| fmt_quantity(&q, 4))
                .unwrap_or_else(|| "—".into()),
            fmt_quantity(&k.loss, 4),
            fmt_quantity(&k.normal_speed2, 4),
            super::analysis::chaotic_normal_speed2(k.a2.value),
            fmt_quantity(&k.residual, 4),
        );
    }
    let _ = writeln!(s, "\n## Pre-collision correlations and flow modes\n");
    let _ = writeln!(
        s,
        "| case | ⟨v1·v2⟩_coll/T | chaos | flow prediction | f (k < k⊥) | f (band) | f | f shear \
         part | K⊥ lowest | S(k) lowest | (1 − f)^(3/2) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for c in &doc.cases {
        let k = &c.cooling;
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} | {:.4} | {} | {} | {} | {} | {} | {} | {:.4} |",
            c.name,
            fmt_quantity(&k.pair_dot, 3),
            k.pair_dot_chaos,
            k.pair_dot_flow,
            fmt_quantity(&k.flow_unstable, 4),
            fmt_quantity(&k.flow_near, 4),
            fmt_quantity(&k.flow, 4),
            fmt_quantity(&k.flow_transverse, 4),
            fmt_quantity(&k.lowest_transverse, 3),
            fmt_quantity(&k.structure, 3),
            k.flow_prediction,
        );
    }
    let _ = writeln!(s, "\n## The equilibrated start\n");
    if let Some(crit) = doc
        .cases
        .iter()
        .find_map(|c| c.relaxation.as_ref().map(|r| r.criterion.clone()))
    {
        let _ = writeln!(s, "Criterion: {crit}.\n");
    }
    let _ = writeln!(
        s,
        "| case | relaxed | χ from τ | a2 from τ | S(k) from τ | χ_eq/χ_E − 1 | a2 (exact \
         −2/(dN+2)) | ⟨g·σ̂⟩/√(πT) (exact 1/(1 − a2/16)) | ⟨v1·v2⟩/T (exact ≈ −0.5) | shell \
         ⟨(g·σ̂)²⟩/4T (exact ≈ 1) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for c in &doc.cases {
        let (Some(r), Some(e)) = (&c.relaxation, &c.equilibrium) else {
            continue;
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} ({:.5}) | {} | {} | {} |",
            c.name,
            if r.relaxed { "yes" } else { "**no**" },
            r.chi_relaxed_from,
            r.a2_relaxed_from,
            r.structure_relaxed_from,
            fmt_quantity(&e.chi_deviation, 4),
            fmt_quantity(&e.a2, 4),
            c.theory.a2_microcanonical,
            fmt_quantity(&e.normal_speed, 4),
            fmt_quantity(&e.pair_dot, 3),
            fmt_quantity(&e.contact_normal_speed2, 3),
        );
    }
    let _ = writeln!(s, "\n## Conclusions (computed from the table)\n");
    for line in conclusions(doc) {
        let _ = writeln!(s, "- {line}");
    }
    let _ = writeln!(s, "\n## Per case, in words\n");
    for c in &doc.cases {
        let _ = writeln!(s, "- `{}`: {}", c.name, cause_line(c));
    }
    s
}

fn scan_largest(doc: &MdCoolingDocument) -> Option<&CaseResult> {
    doc.cases
        .iter()
        .filter(|c| c.name.starts_with("d2-eta0.1-r0.8-") && c.name.ends_with("-eq"))
        .max_by(|a, b| a.box_over_lc.total_cmp(&b.box_over_lc))
}

/// The conclusions: the small-box agreement, the deficit against L/L_c
/// and its cause, each with its significance.
pub fn conclusions(doc: &MdCoolingDocument) -> Vec<String> {
    let mut out = Vec::new();
    let small: Vec<&CaseResult> = doc
        .cases
        .iter()
        .filter(|c| c.box_over_lc < 1.0 && c.collapsed == 0)
        .collect();
    if !small.is_empty() {
        let worst = small
            .iter()
            .max_by(|a, b| {
                (a.cooling.ratio.value - 1.0)
                    .abs()
                    .total_cmp(&(b.cooling.ratio.value - 1.0).abs())
            })
            .expect("non-empty");
        let within = small
            .iter()
            .filter(|c| (c.cooling.ratio.value - 1.0).abs() < 0.01)
            .count();
        let res_ok = small
            .iter()
            .filter(|c| pull(&c.cooling.residual, 1.0).abs() < 3.0)
            .count();
        out.push(format!(
            "Boxes below L_c ({} cases): A/A_E within 1 % of 1 in {within}; the largest \
             deviation is {} ({}). After the measured flow-mode energy, the residual is within \
             3 total errors of 1 in {res_ok} of {}.",
            small.len(),
            percent(&worst.cooling.ratio),
            worst.name,
            small.len(),
        ));
    }
    let scan: Vec<&CaseResult> = doc
        .cases
        .iter()
        .filter(|c| c.name.starts_with("d2-eta0.1-r0.8-") && c.name.ends_with("-eq"))
        .collect();
    if scan.len() >= 2 {
        let mut sc = scan.clone();
        sc.sort_by(|a, b| a.box_over_lc.total_cmp(&b.box_over_lc));
        let row = sc
            .iter()
            .map(|c| {
                format!(
                    "L/L_c = {:.2}: A/A_E = {:.4} ± {:.4}, F_ω = {:.4}, F_loss = {:.4}, f = {:.4}, \
                     residual = {:.4} ± {:.4}",
                    c.box_over_lc,
                    c.cooling.ratio.value,
                    c.cooling.ratio.total(),
                    c.cooling.frequency.value,
                    c.cooling.loss.value,
                    c.cooling.flow.value,
                    c.cooling.residual.value,
                    c.cooling.residual.total()
                )
            })
            .collect::<Vec<_>>()
            .join("; ");
        out.push(format!(
            "Box scan d = 2, η = 0.1, r = 0.8 (the case of issue 23), equilibrated: {row}."
        ));
    }
    if let Some(u) = doc
        .cases
        .iter()
        .find(|c| c.name.starts_with("d2-eta0.1-r0.8-") && c.name.ends_with("-uni"))
    {
        let eq = doc
            .cases
            .iter()
            .find(|c| c.name == u.name.replace("-uni", "-eq"));
        out.push(format!(
            "Start: uniform start at L/L_c = {:.2}: A/A_E = {} (against Enskog with the van \
             Noije–Ernst a2, as `granular md` compares: {}){}.",
            u.box_over_lc,
            fmt_quantity(&u.cooling.ratio, 4),
            fmt_quantity(&u.cooling.ratio_vne, 4),
            eq.map(|e| format!(
                " against {} equilibrated ({:+.1} σ apart)",
                fmt_quantity(&e.cooling.ratio, 4),
                (u.cooling.ratio.value - e.cooling.ratio.value)
                    / u.cooling.ratio.total().hypot(e.cooling.ratio.total())
            ))
            .unwrap_or_default()
        ));
    }
    // the equilibrated start
    let eq: Vec<&CaseResult> = doc
        .cases
        .iter()
        .filter(|c| c.relaxation.is_some())
        .collect();
    if !eq.is_empty() {
        let late: Vec<String> = eq
            .iter()
            .filter_map(|c| {
                let r = c.relaxation.as_ref()?;
                (!r.relaxed).then(|| {
                    format!(
                        "{} (χ from τ = {}, a2 from {}, S(k) from {})",
                        c.name, r.chi_relaxed_from, r.a2_relaxed_from, r.structure_relaxed_from
                    )
                })
            })
            .collect();
        let max_chi = eq
            .iter()
            .filter_map(|c| c.equilibrium.as_ref())
            .map(|e| e.chi_deviation.pull(0.0).abs())
            .fold(0.0, f64::max);
        out.push(format!(
            "Equilibrated start: {} of {} cases meet the relaxation criterion{}; the elastic \
             phase's χ deviates from Enskog's by at most {max_chi:.1} of its errors (the \
             table). The criterion makes 3 tests at 3σ per window, so a single late excursion \
             can be chance; the late ones were not examined further.",
            eq.len() - late.len(),
            eq.len(),
            if late.is_empty() {
                String::new()
            } else {
                format!("; not: {}", late.join(", "))
            }
        ));
    }
    // the check: boxes below L_c, η ≤ 0.05, r ≥ 0.9
    let checked: Vec<String> = doc
        .cases
        .iter()
        .filter(|c| {
            let sc = doc.spec.cases.iter().find(|s| s.name() == c.name);
            sc.is_some_and(|s| s.packing_fraction <= 0.05 && s.restitution >= 0.9)
                && c.box_over_lc < 1.0
        })
        .map(|c| {
            let k = &c.cooling.ratio;
            let within = (k.value - 1.0).abs() < 0.01;
            let ok = within && pull(k, 1.0).abs() < 3.0;
            // within 1 % but resolved: name the factor that carries it
            let why = if within && !ok {
                let dy = c
                    .cooling
                    .frequency_dynamic
                    .as_ref()
                    .map_or(String::new(), |d| {
                        format!(", of which dynamic {}", percent(d))
                    });
                let st = c
                    .cooling
                    .frequency_static
                    .as_ref()
                    .map_or(String::new(), |q| {
                        format!(", χ_eq/χ_E − 1 = {}", percent(q))
                    });
                format!(
                    ": within 1 % but resolved — collision frequency {}{dy}{st}, loss per \
                     collision {}",
                    percent(&c.cooling.frequency),
                    percent(&c.cooling.loss)
                )
            } else {
                String::new()
            };
            format!(
                "{} {} ({:+.1} σ, {}{why})",
                c.name,
                percent(k),
                pull(k, 1.0),
                if ok { "passes" } else { "**fails**" }
            )
        })
        .collect();
    if !checked.is_empty() {
        out.push(format!(
            "The check of issue 23 (L < L_c, η ≤ 0.05, r ≥ 0.9: A/A_E within 1 % and 3 total \
             errors of 1): {}.",
            checked.join("; ")
        ));
    }
    // the largest box of the scan: the factors against the flow's prediction
    if let Some(c) = scan_largest(doc) {
        let k = &c.cooling;
        let f = k.flow.value;
        let loss_is_flow =
            ((k.loss.value - (1.0 - f)) / k.loss.total().hypot(k.flow.total())).abs() < 3.0;
        let pairs_are_flow =
            ((k.pair_dot.value - k.pair_dot_flow) / k.pair_dot.total()).abs() < 3.0;
        let verdict = if loss_is_flow && pairs_are_flow {
            "the loss per collision and the pairs' correlation are those of the measured flow \
             (each within 3 total errors): the deficit is the energy of the long-wavelength flow \
             modes, not a failure of molecular chaos at the scale of a collision"
        } else {
            "the measured flow does **not** account for the loss per collision and the pairs' \
             correlation within 3 total errors"
        };
        out.push(format!(
            "The cause in the largest box ({}, L/L_c = {:.1}): A/A_E − 1 = {} ({:.1} σ); the \
             collision frequency F_ω − 1 = {} against −f/2 ≈ {:+.2} % of a flow holding f = {:.4} \
             ± {:.4} of the energy (the gas collides at the thermal T(1 − f)), the loss per \
             collision F_loss − 1 = {} against −f = {:+.2} % (the flow is not dissipated), and the \
             colliding pairs' ⟨v1·v2⟩_coll/T = {:.3} ± {:.3} against the chaotic {:.3} and the \
             flow's {:.3}; {verdict} (residual {}).",
            c.name,
            c.box_over_lc,
            percent(&k.ratio),
            (k.ratio.value - 1.0) / k.ratio.total(),
            percent(&k.frequency),
            100.0 * ((1.0 - f).sqrt() - 1.0),
            f,
            k.flow.total(),
            percent(&k.loss),
            -100.0 * f,
            k.pair_dot.value,
            k.pair_dot.total(),
            k.pair_dot_chaos,
            k.pair_dot_flow,
            percent(&k.residual),
        ));
    }
    // small systems: the flow correction overshoots
    let few: Vec<&CaseResult> = doc
        .cases
        .iter()
        .filter(|c| c.particles <= 200 && c.cooling.flow.value > 0.005)
        .collect();
    if !few.is_empty() {
        let max = few
            .iter()
            .map(|c| c.cooling.residual.value - 1.0)
            .fold(f64::NEG_INFINITY, f64::max);
        let large: Vec<String> = doc
            .cases
            .iter()
            .filter(|c| c.particles >= 800 && c.cooling.flow.value > 0.005)
            .map(|c| format!("{} {}", c.name, percent(&c.cooling.residual)))
            .collect();
        out.push(format!(
            "Limit of the flow correction: in the {} cases of N ≤ 200 with f > 0.5 % the \
             residual is up to {:+.1} % — there the lowest mode's wavelength L is a few mean \
             free paths, so (presumably) its energy is not a flow that the collisions do not see; \
             with N ≥ 800 and f > 0.5 % the residuals are {}.",
            few.len(),
            100.0 * max,
            if large.is_empty() {
                "not measured".to_string()
            } else {
                large.join(", ")
            }
        ));
    }
    let pulls: Vec<f64> = doc
        .cases
        .iter()
        .filter(|c| c.collapsed == 0)
        .map(|c| pull(&c.cooling.residual, 1.0))
        .collect();
    if !pulls.is_empty() {
        let n3 = pulls.iter().filter(|p| p.abs() > 3.0).count();
        out.push(format!(
            "Over all {} cases the residual A/(A_E(1 − f)^(3/2)) deviates from 1 by more than 3 \
             total errors in {n3}; those cases are what the flow modes do not explain (listed per \
             case below).",
            pulls.len()
        ));
    }
    out
}
