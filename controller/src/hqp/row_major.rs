//! A dense matrix stored row after row, for the constraint rows of the active set: it
//! takes one row at a time (dot products with the iterate and the step, a row into the
//! working set), which a column-major `DMatrix` serves with a strided walk.

/// rows × cols, row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct RowMajor {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl RowMajor {
    /// A rows × cols matrix of zeros.
    #[cfg(test)]
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    /// The rows of a column-major matrix.
    #[cfg(test)]
    pub fn from_dmatrix(m: &nalgebra::DMatrix<f64>) -> Self {
        let (rows, cols) = m.shape();
        Self {
            rows,
            cols,
            data: (0..rows)
                .flat_map(|r| (0..cols).map(move |c| m[(r, c)]))
                .collect(),
        }
    }

    /// Zeros of the given shape, keeping the storage.
    pub fn zero(&mut self, rows: usize, cols: usize) {
        self.rows = rows;
        self.cols = cols;
        self.data.clear();
        self.data.resize(rows * cols, 0.0);
    }

    /// Number of rows.
    pub fn nrows(&self) -> usize {
        self.rows
    }

    /// Row `r`.
    pub fn row(&self, r: usize) -> &[f64] {
        &self.data[r * self.cols..(r + 1) * self.cols]
    }

    /// Row `r`, to write.
    pub fn row_mut(&mut self, r: usize) -> &mut [f64] {
        &mut self.data[r * self.cols..(r + 1) * self.cols]
    }
}

/// a · b summed in index order from +0.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |s, (x, y)| s + x * y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn rows_and_products_are_those_of_the_column_major_matrix() {
        let m = DMatrix::from_fn(3, 4, |r, c| (r * 7 + c * 3) as f64 * 0.1 - 0.55);
        let x = DVector::from_fn(4, |i, _| 1.0 / (i as f64 + 1.5));
        let rm = RowMajor::from_dmatrix(&m);
        assert_eq!(rm.nrows(), 3);
        for r in 0..3 {
            let expected: Vec<f64> = m.row(r).iter().copied().collect();
            assert_eq!(rm.row(r), expected.as_slice());
            let product = dot(rm.row(r), x.as_slice());
            assert_eq!(product.to_bits(), m.row(r).tr_dot(&x).to_bits());
        }
        let mut z = rm.clone();
        z.zero(2, 3);
        assert_eq!(z, RowMajor::zeros(2, 3));
        z.row_mut(1)[2] = 4.0;
        assert_eq!(z.row(1), &[0.0, 0.0, 4.0]);
    }
}
