//! A task's evaluation of a batch: per solution, validity, the objective,
//! the measures, the extra fields the task declares (the maze tasks'
//! `exits` and `escaped`; none for most tasks) and, when asked for,
//! behaviour descriptors. Flat row-major arrays throughout.

use crate::error::{invalid, Result};

/// The element type of an extra field (numpy's `bool`, `int64`, `float64`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dtype {
    Bool,
    I64,
    F64,
}

impl Dtype {
    /// numpy's name of the type.
    pub fn name(self) -> &'static str {
        match self {
            Dtype::Bool => "bool",
            Dtype::I64 => "int64",
            Dtype::F64 => "float64",
        }
    }
}

/// One per-solution extra a task declares: its name, the shape of one
/// solution's value (`[]` for a scalar) and its type. The archive keeps it
/// beside each elite.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    pub name: String,
    pub shape: Vec<usize>,
    pub dtype: Dtype,
}

impl Field {
    pub fn new(name: &str, shape: &[usize], dtype: Dtype) -> Field {
        Field {
            name: name.to_owned(),
            shape: shape.to_vec(),
            dtype,
        }
    }

    /// Numbers per solution.
    pub fn width(&self) -> usize {
        self.shape.iter().product()
    }
}

/// The values of one extra field for a whole batch, n × width, flat.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    Bool(Vec<bool>),
    I64(Vec<i64>),
    F64(Vec<f64>),
}

impl Values {
    /// `len` zeros (false) of `dtype`.
    pub fn zeros(dtype: Dtype, len: usize) -> Values {
        match dtype {
            Dtype::Bool => Values::Bool(vec![false; len]),
            Dtype::I64 => Values::I64(vec![0; len]),
            Dtype::F64 => Values::F64(vec![0.0; len]),
        }
    }

    pub fn dtype(&self) -> Dtype {
        match self {
            Values::Bool(_) => Dtype::Bool,
            Values::I64(_) => Dtype::I64,
            Values::F64(_) => Dtype::F64,
        }
    }

    pub fn len(&self) -> usize {
        match self {
            Values::Bool(v) => v.len(),
            Values::I64(v) => v.len(),
            Values::F64(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn as_bool(&self) -> Option<&[bool]> {
        match self {
            Values::Bool(v) => Some(v),
            _ => None,
        }
    }

    pub fn as_i64(&self) -> Option<&[i64]> {
        match self {
            Values::I64(v) => Some(v),
            _ => None,
        }
    }

    pub fn as_f64(&self) -> Option<&[f64]> {
        match self {
            Values::F64(v) => Some(v),
            _ => None,
        }
    }

    /// The given rows (of `width` numbers each), in that order.
    fn select(&self, width: usize, rows: &[usize]) -> Values {
        match self {
            Values::Bool(v) => Values::Bool(pick(v, width, rows)),
            Values::I64(v) => Values::I64(pick(v, width, rows)),
            Values::F64(v) => Values::F64(pick(v, width, rows)),
        }
    }

    /// Row `slot` takes row `row` of `from` (values of the same type).
    fn copy_row(&mut self, width: usize, slot: usize, from: &Values, row: usize) {
        fn copy<T: Copy>(to: &mut [T], w: usize, slot: usize, from: &[T], row: usize) {
            to[slot * w..(slot + 1) * w].copy_from_slice(&from[row * w..(row + 1) * w]);
        }
        match (self, from) {
            (Values::Bool(a), Values::Bool(b)) => copy(a, width, slot, b, row),
            (Values::I64(a), Values::I64(b)) => copy(a, width, slot, b, row),
            (Values::F64(a), Values::F64(b)) => copy(a, width, slot, b, row),
            _ => unreachable!("rows are copied between evaluations of one task"),
        }
    }
}

fn pick<T: Copy>(v: &[T], w: usize, rows: &[usize]) -> Vec<T> {
    rows.iter()
        .flat_map(|&i| v[i * w..(i + 1) * w].iter().copied())
        .collect()
}

/// One extra field's values for a batch.
#[derive(Debug, Clone, PartialEq)]
pub struct Extra {
    pub field: Field,
    pub values: Values,
}

/// Per-solution results of a batch, flat row-major arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub n: usize,
    /// Measures per solution (2 for the maze tasks: the end point).
    pub n_measures: usize,
    pub valid: Vec<bool>,
    pub objective: Vec<f64>,
    /// n × n_measures.
    pub measures: Vec<f64>,
    /// The task's extra fields ([`crate::tasks::Task::extra_fields`]), in
    /// the order it declares them.
    pub extras: Vec<Extra>,
    /// Numbers per behaviour descriptor (2 × points); 0 when none were
    /// asked for.
    pub descriptor_width: usize,
    /// n × descriptor_width: the behaviour descriptors, when asked for.
    pub descriptors: Vec<f64>,
}

impl Evaluation {
    /// `n` rows, not valid yet, with `n_measures` measures and the extra
    /// `fields` (zero) each.
    pub fn new(n: usize, n_measures: usize, fields: &[Field]) -> Evaluation {
        Evaluation {
            n,
            n_measures,
            valid: vec![false; n],
            objective: vec![0.0; n],
            measures: vec![0.0; n_measures * n],
            extras: fields
                .iter()
                .map(|f| Extra {
                    field: f.clone(),
                    values: Values::zeros(f.dtype, n * f.width()),
                })
                .collect(),
            descriptor_width: 0,
            descriptors: Vec::new(),
        }
    }

    /// The values of the extra field `name`, if the task declares it.
    pub fn extra(&self, name: &str) -> Option<&Values> {
        self.extras
            .iter()
            .find(|e| e.field.name == name)
            .map(|e| &e.values)
    }

    /// Row `slot` takes row `row` of `from` (an evaluation of the same
    /// widths and fields).
    pub fn copy_row(&mut self, slot: usize, from: &Evaluation, row: usize) {
        let (m, w) = (self.n_measures, self.descriptor_width);
        self.valid[slot] = from.valid[row];
        self.objective[slot] = from.objective[row];
        self.measures[slot * m..(slot + 1) * m]
            .copy_from_slice(&from.measures[row * m..(row + 1) * m]);
        for (e, f) in self.extras.iter_mut().zip(&from.extras) {
            e.values.copy_row(e.field.width(), slot, &f.values, row);
        }
        self.descriptors[slot * w..(slot + 1) * w]
            .copy_from_slice(&from.descriptors[row * w..(row + 1) * w]);
    }

    /// The given rows, in that order.
    pub fn select(&self, rows: &[usize]) -> Evaluation {
        Evaluation {
            n: rows.len(),
            n_measures: self.n_measures,
            valid: pick(&self.valid, 1, rows),
            objective: pick(&self.objective, 1, rows),
            measures: pick(&self.measures, self.n_measures, rows),
            extras: self
                .extras
                .iter()
                .map(|e| Extra {
                    field: e.field.clone(),
                    values: e.values.select(e.field.width(), rows),
                })
                .collect(),
            descriptor_width: self.descriptor_width,
            descriptors: pick(&self.descriptors, self.descriptor_width, rows),
        }
    }

    /// This evaluation with its descriptors (n × `width`, flat).
    pub fn with_descriptors(mut self, width: usize, descriptors: Vec<f64>) -> Evaluation {
        debug_assert_eq!(descriptors.len(), self.n * width);
        self.descriptor_width = width;
        self.descriptors = descriptors;
        self
    }

    /// Is this a well-formed evaluation of `n` solutions with the extra
    /// `fields` a task declares (the seam's check on a task's own code)?
    pub fn check(&self, n: usize, fields: &[Field]) -> Result<()> {
        let n_ok = self.n == n
            && self.valid.len() == n
            && self.objective.len() == n
            && self.measures.len() == n * self.n_measures
            && self.descriptors.len() == n * self.descriptor_width;
        if !n_ok {
            return invalid(format!(
                "the task's evaluation of {n} solutions has rows of the wrong length"
            ));
        }
        let declared = self.extras.len() == fields.len()
            && self.extras.iter().zip(fields).all(|(e, f)| {
                e.field == *f && e.values.dtype() == f.dtype && e.values.len() == n * f.width()
            });
        if !declared {
            return invalid("the task's evaluation does not have the extra fields it declares");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_rows() -> Evaluation {
        let fields = [
            Field::new("hits", &[2], Dtype::I64),
            Field::new("ok", &[], Dtype::Bool),
        ];
        let mut ev = Evaluation::new(2, 1, &fields);
        ev.valid = vec![true, false];
        ev.objective = vec![1.0, 2.0];
        ev.measures = vec![0.1, 0.2];
        ev.extras[0].values = Values::I64(vec![1, 2, 3, 4]);
        ev.extras[1].values = Values::Bool(vec![true, false]);
        ev.with_descriptors(0, vec![])
    }

    #[test]
    fn rows_are_selected_and_copied_with_their_extras() {
        let ev = two_rows();
        ev.check(
            2,
            &[
                Field::new("hits", &[2], Dtype::I64),
                Field::new("ok", &[], Dtype::Bool),
            ],
        )
        .unwrap();
        let s = ev.select(&[1, 0, 1]);
        assert_eq!(s.objective, vec![2.0, 1.0, 2.0]);
        assert_eq!(
            s.extra("hits").unwrap().as_i64().unwrap(),
            &[3, 4, 1, 2, 3, 4]
        );
        assert_eq!(
            s.extra("ok").unwrap().as_bool().unwrap(),
            &[false, true, false]
        );
        let mut c = ev.clone();
        c.copy_row(0, &ev, 1);
        assert_eq!(c.extra("hits").unwrap().as_i64().unwrap(), &[3, 4, 3, 4]);
        assert_eq!(c.valid, vec![false, false]);
        assert!(ev.extra("nothing").is_none());
    }

    #[test]
    fn an_evaluation_unlike_its_declaration_is_refused() {
        let ev = two_rows();
        assert!(ev.check(3, &[]).is_err());
        assert!(ev.check(2, &[]).is_err());
        assert!(ev
            .check(
                2,
                &[
                    Field::new("hits", &[2], Dtype::F64),
                    Field::new("ok", &[], Dtype::Bool),
                ]
            )
            .is_err());
    }
}
