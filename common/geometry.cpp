#include "common/geometry.h"

#include <stdexcept>

namespace quadland {

Pose MakePose(const Mat3& R, const Vec3& t) {
  if (!R.allFinite() || !t.allFinite()) throw std::invalid_argument("MakePose: non-finite input");
  if ((R.transpose() * R - Mat3::Identity()).norm() > 1e-6 || R.determinant() < 0.0) {
    throw std::invalid_argument("MakePose: rotation is not orthonormal and right-handed");
  }
  Pose T = Pose::Identity();
  T.linear() = R;
  T.translation() = t;
  return T;
}

}  // namespace quadland
