//! Runs of equal ids in an instance-id image. Neighbouring pixels mostly share an id, so per-id
//! work over a whole image (masks, pixel counts) goes run by run instead of pixel by pixel.

use std::ops::Range;

/// The runs of equal values of `ids`, in order, as `(id, start..end)`: each run non-empty and as
/// long as it goes (the next run starts with a different id), together covering `ids`.
pub fn id_runs(ids: &[u32]) -> IdRuns<'_> {
    IdRuns { ids, next: 0 }
}

/// The iterator [`id_runs`] returns.
#[derive(Clone, Debug)]
pub struct IdRuns<'a> {
    ids: &'a [u32],
    /// Where the next run starts.
    next: usize,
}

impl Iterator for IdRuns<'_> {
    type Item = (u32, Range<usize>);

    fn next(&mut self) -> Option<Self::Item> {
        let (ids, start) = (self.ids, self.next);
        let id = *ids.get(start)?;
        // A run's end is found 16 values at a time (a comparison that vectorises), then one by
        // one.
        let mut end = start + 1;
        while let Some(block) = ids.get(end..end + 16) {
            if !block.iter().fold(true, |same, v| same & (*v == id)) {
                break;
            }
            end += 16;
        }
        while end < ids.len() && ids[end] == id {
            end += 1;
        }
        self.next = end;
        Some((id, start..end))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The runs found value by value.
    fn reference_runs(ids: &[u32]) -> Vec<(u32, Range<usize>)> {
        let mut runs: Vec<(u32, Range<usize>)> = Vec::new();
        for (k, id) in ids.iter().enumerate() {
            match runs.last_mut() {
                Some((last, range)) if last == id => range.end = k + 1,
                _ => runs.push((*id, k..k + 1)),
            }
        }
        runs
    }

    #[test]
    fn an_empty_image_has_no_runs_and_a_uniform_one_has_one() {
        assert_eq!(id_runs(&[]).count(), 0);
        assert_eq!(id_runs(&[7; 100]).collect::<Vec<_>>(), vec![(7, 0..100)]);
    }

    #[test]
    fn runs_end_where_the_id_changes_inside_and_across_blocks_of_16() {
        let mut ids = vec![0u32; 40];
        ids[17] = 3;
        ids[33..].fill(5);
        assert_eq!(
            id_runs(&ids).collect::<Vec<_>>(),
            vec![(0, 0..17), (3, 17..18), (0, 18..33), (5, 33..40)]
        );
    }

    proptest! {
        /// Long runs (blocks of 16 compared at once) and short ones alike split as value by value.
        #[test]
        fn runs_equal_the_value_by_value_split(
            runs in prop::collection::vec((0u32..4, 1usize..40), 0..30)
        ) {
            let ids: Vec<u32> = runs.iter().flat_map(|(id, n)| std::iter::repeat_n(*id, *n)).collect();
            prop_assert_eq!(id_runs(&ids).collect::<Vec<_>>(), reference_runs(&ids));
        }
    }
}
