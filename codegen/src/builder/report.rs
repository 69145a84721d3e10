//! The Markdown report of a generated model: operation counts, functions and lines.

use super::{GeneratedModel, GeneratedVariant};

impl GeneratedModel {
    pub fn total_operations(&self) -> usize {
        self.variants.iter().map(|v| v.operations.emitted).sum()
    }

    /// A Markdown table: each variant's operation counts, largest function and lines.
    pub fn report(&self) -> String {
        let mut s = format!(
            "### `{}`\n\n{} coordinates; generated in {:.1} ms; {} operations in all.\n\n| strategy | order | emitted | tip | at | tip_jacobian | jacobian_at | largest fn | fns | lines |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
            self.name,
            self.coordinates.len(),
            self.generation_time.as_secs_f64() * 1e3,
            self.total_operations()
        );
        for v in self.variants.iter().filter(|v| v.segments.is_none()) {
            let o = v.operations;
            s += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                v.path.name(),
                v.order,
                o.emitted,
                o.tip,
                o.at,
                o.tip_jacobian,
                o.jacobian_at,
                v.largest_part,
                v.functions,
                v.lines()
            );
        }
        let magnus: Vec<&GeneratedVariant> = self
            .variants
            .iter()
            .filter(|v| v.segments.is_some())
            .collect();
        if !magnus.is_empty() {
            s += "\nMagnus on SE(3) (order of the method, equal segments of `[0, ξ]`); besides the\noperations, 3 `ritz::se3` calls per segment in `tip`, `at` and 6 in the Jacobian functions.\n\n| order | segments | emitted | tip | at | tip_jacobian | jacobian_at | largest fn | fns | lines |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
            for v in magnus {
                let o = v.operations;
                s += &format!(
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                    v.order,
                    v.segments.unwrap_or(0),
                    o.emitted,
                    o.tip,
                    o.at,
                    o.tip_jacobian,
                    o.jacobian_at,
                    v.largest_part,
                    v.functions,
                    v.lines()
                );
            }
        }
        s
    }
}
