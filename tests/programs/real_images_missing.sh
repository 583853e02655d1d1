#!/usr/bin/env bash
# Tests that need the real laser-stripe images (../shared/data/real-stripes) fail in CI when
# the images are missing, and say loudly that they are skipped elsewhere (issue 22, item 11:
# a clone without the data tested nothing and said nothing; CenterLineReal looked in a fixed
# /work/shared path and skipped quietly, even on CI). SEAMTRACK_REAL_STRIPES points the
# tests at a folder that does not exist.
set -u
bin=$1; src=$2
. "$src/tests/programs/lib.bash"
tests="$bin/seamtrack_unit_tests"
[ -x "$tests" ] || { echo "no $tests: nothing to check"; echo "ok"; exit 0; }
needs='CenterLineReal.*:ExtractRealImages.*:FeaturesRealImages.*:SimRealism.TheRealImagesAreMeasurable:SimRealism.RealSensorPresetStripesHaveTheRealImagesStatistics:SimRealism.OldDefaultStripesMissTheRealSpeckleOrProfile'
missing="$work/no-such-folder"

# CI=true: every one of them fails, naming the missing folder.
expect_nonzero "CI without the real images" env CI=true SEAMTRACK_REAL_STRIPES="$missing" "$tests" --gtest_filter="$needs"
for t in CenterLineReal.EveryImageGivesACentreLine ExtractRealImages.EveryLabelledImageAnsweredWithinItsToleranceOrRefused \
         ExtractRealImages.FlippedImagesGiveTheFlippedAnswer FeaturesRealImages.EveryImageGivesAnAnswerOrAReason \
         FeaturesRealImages.InsideCornerOfTest107 SimRealism.TheRealImagesAreMeasurable; do
  expect_line "$out" "\[  FAILED  \] $t" "CI: $t fails without the images"
done
expect_line "$out" "no-such-folder" "CI: the missing folder named"

# Elsewhere: skipped, and said so on stderr.
expect_exit 0 "without the real images, not on CI" env -u CI SEAMTRACK_REAL_STRIPES="$missing" "$tests" --gtest_filter="$needs"
expect_line "$err" "no-such-folder not found: .* is NOT checked \(SKIPPED\)" "not on CI: the skip said loudly"
expect_line "$out" "\[  SKIPPED \] CenterLineReal.EveryImageGivesACentreLine" "not on CI: CenterLineReal skipped"

# The real images' program test honours the same folder.
expect_exit 1 "real_images.sh on CI without the images" env CI=true SEAMTRACK_REAL_STRIPES="$missing" \
  bash "$src/tests/programs/real_images.sh" "$bin" "$src"
finish
