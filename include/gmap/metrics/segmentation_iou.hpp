/// @file
/// Part-segmentation metrics of the GMAP paper's Table 1 ("Segmentation (mIoU%)"): per-part IoU,
/// mean IoU, the SegmentationIoUStats accumulator (confusion counts over a dataset) and the
/// binary accuracy of Seg-Net's movable/immovable mask.
///
/// Label convention shared by every function here:
/// - labels are integers; a label in [0, K) is a part (class) id;
/// - a point whose **true** label is negative is ignored: it is not counted anywhere;
/// - a point with a valid true label and a negative **predicted** label counts as a miss (a
///   false negative of its true class, a false positive of no class), so abstaining can never
///   raise a score;
/// - a label ≥ K (predicted or true) is an error.
///
/// With P_k = {i : truth_i ≥ 0, pred_i = k} and T_k = {i : truth_i = k}, the IoU of class k is
/// IoU_k = |P_k ∩ T_k| / |P_k ∪ T_k|. A class with P_k ∪ T_k = ∅ is *absent*: its IoU is NaN
/// and it is left out of the mean, mIoU = (1/|present|) Σ_{k present} IoU_k.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <type_traits>

#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"

namespace gmap::detail {

/// Quiet NaN of `Scalar` (through its underlying real type).
template <class Scalar>
Scalar metrics_nan() {
  return Scalar(std::numeric_limits<real_t<Scalar>>::quiet_NaN());
}

/// A label as a signed 64-bit value (unsigned labels are never negative).
template <class Label>
long long metrics_label(const Label& v) {
  static_assert(std::is_integral_v<Label>,
                "gmap::metrics: labels must be an integer (or bool) Eigen vector, e.g. "
                "Eigen::VectorXi; round or cast predicted scores to class ids first");
  return static_cast<long long>(v);
}

/// Throws unless `x` is a vector (one row or one column; an empty object is accepted).
template <class Derived>
void metrics_check_vector(const Eigen::MatrixBase<Derived>& x, const char* caller,
                          const char* name) {
  if (x.size() > 0 && x.rows() != 1 && x.cols() != 1)
    detail::raise<invalid_argument>(caller, name, " is ", x.rows(), "x", x.cols(),
                                    "; pass an #N label vector (one label per point)");
}

/// Checks a (pred, truth) label pair for K classes (STYLE R8 tier 3).
template <class DerivedP, class DerivedT>
void metrics_check_labels(const Eigen::MatrixBase<DerivedP>& pred,
                          const Eigen::MatrixBase<DerivedT>& truth, Eigen::Index K,
                          const char* caller) {
  if (K <= 0)
    detail::raise<invalid_argument>(caller, "number of classes K = ", K,
                                    " is not positive; pass the number of part labels (K >= 1)");
  metrics_check_vector(pred, caller, "pred");
  metrics_check_vector(truth, caller, "truth");
  if (pred.size() != truth.size())
    detail::raise<invalid_argument>(caller, "pred has ", pred.size(), " labels but truth has ",
                                    truth.size(),
                                    "; pass one predicted and one true label per point");
  for (Eigen::Index i = 0; i < pred.size(); ++i) {
    const long long p = metrics_label(pred(i)), t = metrics_label(truth(i));
    if (t >= K)
      detail::raise<invalid_argument>(caller, "truth(", i, ") = ", t, " is >= K = ", K,
                                      "; labels must be in [0, K), or negative to ignore a point");
    if (p >= K)
      detail::raise<invalid_argument>(caller, "pred(", i, ") = ", p, " is >= K = ", K,
                                      "; labels must be in [0, K), or negative for no prediction");
  }
}

/// IoU = tp / (np + nt − tp) as Scalar, NaN when the union is empty. The ratio is formed in
/// double so that counts above 2^24 stay exact before the division even for float.
template <class Scalar>
Scalar metrics_iou(std::int64_t tp, std::int64_t np, std::int64_t nt) {
  const std::int64_t uni = np + nt - tp;
  if (uni <= 0) return metrics_nan<Scalar>();
  return Scalar(static_cast<double>(tp) / static_cast<double>(uni));
}

}  // namespace gmap::detail

namespace gmap::metrics {

/// Per-part IoU of one labelled cloud (Table 1 "Segmentation (mIoU%)", before the mean).
///
/// IoU_k = |P_k ∩ T_k| / |P_k ∪ T_k| with the sets of the file comment; absent classes
/// (P_k ∪ T_k = ∅) get NaN.
/// @tparam DerivedP, DerivedT  integer (or bool) Eigen vectors
/// @tparam DerivedI            a floating-point Eigen vector type (its Scalar is the result type)
/// @param[in]  pred   #N predicted labels: [0, K), or negative for "no prediction" (a miss)
/// @param[in]  truth  #N true labels: [0, K), or negative to ignore the point
/// @param[in]  K      number of classes, K ≥ 1
/// @param[out] iou    K per-class IoU in [0, 1], NaN for absent classes
/// @return the number of present classes (those with a non-NaN IoU)
/// @throws gmap::invalid_argument if K ≤ 0, pred or truth is not a vector, their lengths
///   differ, or a label is ≥ K
template <class DerivedP, class DerivedT, class DerivedI>
Eigen::Index segmentation_iou(const Eigen::MatrixBase<DerivedP>& pred,
                              const Eigen::MatrixBase<DerivedT>& truth, Eigen::Index K,
                              Eigen::PlainObjectBase<DerivedI>& iou) {
  static_assert(DerivedI::IsVectorAtCompileTime,
                "gmap::metrics::segmentation_iou: iou must be an Eigen vector type");
  using Scalar = typename DerivedI::Scalar;
  detail::metrics_check_labels(pred, truth, K, "segmentation_iou");
  // Pass 1: true positives, predicted and true counts over the evaluated points.
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1> tp = Eigen::Matrix<std::int64_t, -1, 1>::Zero(K),
                                                 np = tp, nt = tp;
  for (Eigen::Index i = 0; i < pred.size(); ++i) {
    const long long p = detail::metrics_label(pred(i)), t = detail::metrics_label(truth(i));
    if (t < 0) continue;
    ++nt(t);
    if (p >= 0) ++np(p);
    if (p == t) ++tp(t);
  }
  // Pass 2: ratios.
  iou.resize(K);
  Eigen::Index present = 0;
  for (Eigen::Index k = 0; k < K; ++k) {
    iou(k) = detail::metrics_iou<Scalar>(tp(k), np(k), nt(k));
    if (np(k) + nt(k) - tp(k) > 0) ++present;
  }
  return present;
}

/// segmentation_iou() returning the K per-class IoU by value (thin wrapper).
/// @tparam Scalar  result type (float or double)
/// @return K per-class IoU, NaN for absent classes
template <class Scalar, class DerivedP, class DerivedT>
Eigen::Matrix<Scalar, Eigen::Dynamic, 1> segmentation_iou(const Eigen::MatrixBase<DerivedP>& pred,
                                                          const Eigen::MatrixBase<DerivedT>& truth,
                                                          Eigen::Index K) {
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> iou;
  segmentation_iou(pred, truth, K, iou);
  return iou;
}

/// Mean IoU of one labelled cloud over its present classes (Table 1 "Segmentation (mIoU%)" for a
/// single sample; multiply by 100 for the table's percent).
///
/// mIoU = (1/|present|) Σ_{k present} IoU_k. For a dataset, see SegmentationIoUStats, which
/// offers both the average of this per-sample value and the dataset-accumulated mIoU.
/// @tparam Scalar  result type (float or double)
/// @param[in] pred   #N predicted labels (see segmentation_iou)
/// @param[in] truth  #N true labels (see segmentation_iou)
/// @param[in] K      number of classes, K ≥ 1
/// @return mIoU in [0, 1]; NaN when no class is present (no point has a label ≥ 0 in truth)
/// @throws gmap::invalid_argument as segmentation_iou (the message names segmentation_iou)
template <class Scalar, class DerivedP, class DerivedT>
Scalar mean_segmentation_iou(const Eigen::MatrixBase<DerivedP>& pred,
                             const Eigen::MatrixBase<DerivedT>& truth, Eigen::Index K) {
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> iou;
  const Eigen::Index present = segmentation_iou(pred, truth, K, iou);
  if (present == 0) return detail::metrics_nan<Scalar>();
  Scalar sum = Scalar(0);
  for (Eigen::Index k = 0; k < K; ++k)
    if (iou(k) == iou(k)) sum += iou(k);  // NaN (absent) fails x == x
  return sum / Scalar(present);
}

/// Accuracy of Seg-Net's binary movable/immovable mask (Fig. 2(d) "mobility prediction"):
/// the fraction of evaluated points whose predicted flag equals the true flag.
///
/// A point is evaluated when its true flag is 0 or 1 (negative = ignore); a negative predicted
/// flag on an evaluated point counts as wrong. For a dataset-wide value, accumulate with
/// SegmentationIoUStats(2) and read accuracy().
/// @tparam Scalar  result type (float or double)
/// @param[in] pred   #N predicted flags: 1 movable, 0 immovable, negative for no prediction
/// @param[in] truth  #N true flags: 1 movable, 0 immovable, negative to ignore the point
/// @return accuracy in [0, 1]; NaN when no point is evaluated
/// @throws gmap::invalid_argument if a flag is ≥ 2, pred or truth is not a vector, or their
///   lengths differ
template <class Scalar, class DerivedP, class DerivedT>
Scalar binary_accuracy(const Eigen::MatrixBase<DerivedP>& pred,
                       const Eigen::MatrixBase<DerivedT>& truth) {
  detail::metrics_check_labels(pred, truth, 2, "binary_accuracy");
  std::int64_t evaluated = 0, correct = 0;
  for (Eigen::Index i = 0; i < pred.size(); ++i) {
    const long long p = detail::metrics_label(pred(i)), t = detail::metrics_label(truth(i));
    if (t < 0) continue;
    ++evaluated;
    if (p == t) ++correct;
  }
  if (evaluated == 0) return detail::metrics_nan<Scalar>();
  return Scalar(static_cast<double>(correct) / static_cast<double>(evaluated));
}

/// Dataset-wide segmentation scores built up sample by sample from confusion counts (Table 1
/// "Segmentation (mIoU%)").
///
/// Two conventions are offered, because papers differ and GMAP does not say which it used:
/// - **dataset-accumulated** (iou(), mean_iou()): the counts of all samples are summed first and
///   IoU_k is taken once over the whole dataset (the semantic-segmentation convention, e.g.
///   S3DIS/ScanNet); large clouds weigh more.
/// - **per-sample-averaged** (sample_mean_iou(), sample_class_iou()): each sample's mIoU (or
///   IoU_k) is computed on its own and then averaged over samples (the ShapeNet-part "instance
///   mIoU" convention); every sample weighs the same. Samples in which nothing is present are
///   skipped (num_scored_samples()); for sample_class_iou() a sample counts for class k only if
///   k is present in it.
/// Counts are exact 64-bit integers; averages of per-sample values are summed in double.
///
/// Invariant: confusion() is K × K (rows true class, columns predicted class) and unpredicted()
/// has K entries (true class, negative prediction); their sum is num_points().
/// @tparam Scalar  type of the returned scores (float or double)
template <class Scalar>
class SegmentationIoUStats {
 public:
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using CountMatrix = Eigen::Matrix<std::int64_t, Eigen::Dynamic, Eigen::Dynamic>;
  using CountVector = Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>;

  /// An empty accumulator for K classes.
  /// @param[in] K  number of classes, K ≥ 1 (2 for the movable/immovable mask)
  /// @throws gmap::invalid_argument if K ≤ 0
  explicit SegmentationIoUStats(Eigen::Index K) {
    if (K <= 0)
      detail::raise<invalid_argument>("SegmentationIoUStats", "number of classes K = ", K,
                                      " is not positive; pass the number of part labels (K >= 1)");
    confusion_ = CountMatrix::Zero(K, K);
    unpredicted_ = CountVector::Zero(K);
    class_sum_ = Eigen::VectorXd::Zero(K);
    class_samples_ = CountVector::Zero(K);
  }

  /// Adds one labelled cloud: its counts go into the dataset totals and its own mIoU and IoU_k
  /// into the per-sample averages.
  /// @param[in] pred   #N predicted labels (see segmentation_iou), any N ≥ 0
  /// @param[in] truth  #N true labels (see segmentation_iou)
  /// @throws gmap::invalid_argument as segmentation_iou (the message names
  ///   SegmentationIoUStats::add); the accumulator is unchanged when it throws
  template <class DerivedP, class DerivedT>
  void add(const Eigen::MatrixBase<DerivedP>& pred, const Eigen::MatrixBase<DerivedT>& truth) {
    const Eigen::Index K = num_classes();
    detail::metrics_check_labels(pred, truth, K, "SegmentationIoUStats::add");
    CountVector tp = CountVector::Zero(K), np = tp, nt = tp;
    for (Eigen::Index i = 0; i < pred.size(); ++i) {
      const long long p = detail::metrics_label(pred(i)), t = detail::metrics_label(truth(i));
      if (t < 0) continue;
      ++nt(t);
      if (p >= 0) {
        ++np(p);
        ++confusion_(t, p);
      } else {
        ++unpredicted_(t);
      }
      if (p == t) ++tp(t);
    }
    ++samples_;
    double sum = 0;
    Eigen::Index present = 0;
    for (Eigen::Index k = 0; k < K; ++k) {
      const double iou = detail::metrics_iou<double>(tp(k), np(k), nt(k));
      if (!(iou == iou)) continue;  // absent in this sample
      sum += iou;
      ++present;
      class_sum_(k) += iou;
      ++class_samples_(k);
    }
    if (present > 0) {
      sample_miou_sum_ += sum / static_cast<double>(present);
      ++scored_samples_;
    }
  }

  /// Adds the counts and per-sample sums of `other` (e.g. from another thread or shard).
  /// @throws gmap::invalid_argument if the numbers of classes differ
  void merge(const SegmentationIoUStats& other) {
    if (other.num_classes() != num_classes())
      detail::raise<invalid_argument>(
          "SegmentationIoUStats::merge", "other has K = ", other.num_classes(),
          " classes but this has K = ", num_classes(), "; merge accumulators of the same K");
    confusion_ += other.confusion_;
    unpredicted_ += other.unpredicted_;
    class_sum_ += other.class_sum_;
    class_samples_ += other.class_samples_;
    sample_miou_sum_ += other.sample_miou_sum_;
    scored_samples_ += other.scored_samples_;
    samples_ += other.samples_;
  }

  /// Forgets every sample (K is kept).
  void reset() { *this = SegmentationIoUStats(num_classes()); }

  /// Number of classes K.
  Eigen::Index num_classes() const { return confusion_.rows(); }
  /// Number of add() calls (merged ones included).
  std::int64_t num_samples() const { return samples_; }
  /// Number of samples with at least one present class (those averaged by sample_mean_iou()).
  std::int64_t num_scored_samples() const { return scored_samples_; }
  /// Number of evaluated points (true label ≥ 0) over all samples.
  std::int64_t num_points() const { return confusion_.sum() + unpredicted_.sum(); }
  /// K × K counts: entry (t, p) is the number of evaluated points of true class t predicted p.
  const CountMatrix& confusion() const { return confusion_; }
  /// K counts: entry t is the number of points of true class t with a negative prediction.
  const CountVector& unpredicted() const { return unpredicted_; }

  /// Whether class k occurs in the accumulated truth or predictions (its dataset IoU is defined).
  /// @pre 0 ≤ k < K
  bool present(Eigen::Index k) const {
    GMAP_ASSERT(k >= 0 && k < num_classes(), "SegmentationIoUStats::present: k out of range");
    return union_count(k) > 0;
  }

  /// Dataset-accumulated per-class IoU: IoU_k over the summed counts of all samples.
  /// @param[out] iou  K values in [0, 1], NaN for classes never present
  template <class DerivedI>
  void iou(Eigen::PlainObjectBase<DerivedI>& iou) const {
    static_assert(DerivedI::IsVectorAtCompileTime,
                  "gmap::metrics::SegmentationIoUStats::iou: iou must be an Eigen vector type");
    const Eigen::Index K = num_classes();
    iou.resize(K);
    for (Eigen::Index k = 0; k < K; ++k)
      iou(k) = detail::metrics_iou<typename DerivedI::Scalar>(
          confusion_(k, k), confusion_.col(k).sum(), confusion_.row(k).sum() + unpredicted_(k));
  }
  /// iou() by value.
  Vector iou() const {
    Vector v;
    iou(v);
    return v;
  }

  /// Dataset-accumulated mIoU: the mean of iou() over the classes present in the dataset.
  /// @return mIoU in [0, 1]; NaN when no class is present
  Scalar mean_iou() const {
    const Eigen::Matrix<double, Eigen::Dynamic, 1> v = iou_double();
    double sum = 0;
    Eigen::Index present = 0;
    for (Eigen::Index k = 0; k < v.size(); ++k) {
      if (!(v(k) == v(k))) continue;  // absent class (NaN)
      sum += v(k);
      ++present;
    }
    if (present == 0) return detail::metrics_nan<Scalar>();
    return Scalar(sum / static_cast<double>(present));
  }

  /// Per-sample-averaged mIoU: the mean over scored samples of each sample's
  /// mean_segmentation_iou().
  /// @return in [0, 1]; NaN when no sample was scored
  Scalar sample_mean_iou() const {
    if (scored_samples_ == 0) return detail::metrics_nan<Scalar>();
    return Scalar(sample_miou_sum_ / static_cast<double>(scored_samples_));
  }

  /// Per-sample-averaged per-class IoU: entry k is the mean of IoU_k over the samples in which
  /// class k is present.
  /// @return K values in [0, 1], NaN for classes present in no sample
  Vector sample_class_iou() const {
    Vector v(num_classes());
    for (Eigen::Index k = 0; k < num_classes(); ++k)
      v(k) = class_samples_(k) == 0
                 ? detail::metrics_nan<Scalar>()
                 : Scalar(class_sum_(k) / static_cast<double>(class_samples_(k)));
    return v;
  }

  /// Dataset point accuracy: correctly labelled points / evaluated points (for K = 2, the
  /// binary_accuracy() of the movable mask over the whole dataset).
  /// @return in [0, 1]; NaN when no point was evaluated
  Scalar accuracy() const {
    const std::int64_t n = num_points();
    if (n == 0) return detail::metrics_nan<Scalar>();
    return Scalar(static_cast<double>(confusion_.trace()) / static_cast<double>(n));
  }

 private:
  std::int64_t union_count(Eigen::Index k) const {
    return confusion_.col(k).sum() + confusion_.row(k).sum() + unpredicted_(k) - confusion_(k, k);
  }
  Eigen::Matrix<double, Eigen::Dynamic, 1> iou_double() const {
    Eigen::Matrix<double, Eigen::Dynamic, 1> v;
    iou(v);
    return v;
  }

  CountMatrix confusion_;       // K × K, rows true, columns predicted
  CountVector unpredicted_;     // K, true class with a negative prediction
  Eigen::VectorXd class_sum_;   // K, Σ over samples where k is present of IoU_k
  CountVector class_samples_;   // K, number of those samples
  double sample_miou_sum_ = 0;  // Σ over scored samples of the sample mIoU
  std::int64_t scored_samples_ = 0;
  std::int64_t samples_ = 0;
};

using SegmentationIoUStatsf = SegmentationIoUStats<float>;
using SegmentationIoUStatsd = SegmentationIoUStats<double>;

}  // namespace gmap::metrics
