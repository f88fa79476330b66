#include "gf/runtime/thin_products.h"

#include <algorithm>

namespace gf {

namespace {

// Eigen's packet of doubles at this build's vector width (8 with AVX-512, 4 with AVX, 2 with SSE2).
using Packet = Eigen::internal::packet_traits<double>::type;
constexpr Eigen::Index kLanes = Eigen::internal::packet_traits<double>::size;
using Eigen::internal::ploadu;
using Eigen::internal::pmadd;
using Eigen::internal::predux;
using Eigen::internal::pset1;
using Eigen::internal::pstoreu;

// K columns of B and Ct (K <= 3), two columns of P at a time: each column of P is loaded once and
// feeds both U's axpy (U += P_j B_j,:) and W's dot products (W_:,j = Ct^T P_j).
template <int K>
void products_chunk(const Eigen::Ref<const Eigen::MatrixXd>& P, const double* const* b, const double* const* ct,
                    double* const* u, double* w, Eigen::Index ldw) {
  const Eigen::Index r = P.rows(), c = P.cols(), body = r / kLanes * kLanes;
  for (int q = 0; q < K; ++q) std::fill(u[q], u[q] + r, 0.0);
  Eigen::Index j = 0;
  for (; j + 1 < c; j += 2) {
    const double* p0 = P.col(j).data();
    const double* p1 = P.col(j + 1).data();
    Packet b0[K], b1[K], a0[K], a1[K];
    for (int q = 0; q < K; ++q) {
      b0[q] = pset1<Packet>(b[q][j]);
      b1[q] = pset1<Packet>(b[q][j + 1]);
      a0[q] = a1[q] = pset1<Packet>(0.0);
    }
    for (Eigen::Index i = 0; i < body; i += kLanes) {
      const Packet x0 = ploadu<Packet>(p0 + i), x1 = ploadu<Packet>(p1 + i);
      for (int q = 0; q < K; ++q) {
        pstoreu(u[q] + i, pmadd(x1, b1[q], pmadd(x0, b0[q], ploadu<Packet>(u[q] + i))));
        const Packet y = ploadu<Packet>(ct[q] + i);
        a0[q] = pmadd(y, x0, a0[q]);
        a1[q] = pmadd(y, x1, a1[q]);
      }
    }
    for (int q = 0; q < K; ++q) {
      double s0 = predux(a0[q]), s1 = predux(a1[q]);
      for (Eigen::Index i = body; i < r; ++i) {
        u[q][i] += p0[i] * b[q][j] + p1[i] * b[q][j + 1];
        s0 += ct[q][i] * p0[i];
        s1 += ct[q][i] * p1[i];
      }
      w[q + j * ldw] = s0;
      w[q + (j + 1) * ldw] = s1;
    }
  }
  for (; j < c; ++j) {
    const double* p0 = P.col(j).data();
    for (int q = 0; q < K; ++q) {
      double s = 0;
      for (Eigen::Index i = 0; i < r; ++i) {
        u[q][i] += p0[i] * b[q][j];
        s += ct[q][i] * p0[i];
      }
      w[q + j * ldw] = s;
    }
  }
}

// P += Σ_q U_q W_q,: for K <= 8 columns of U: one read-modify-write of each column of P. Two
// columns of P and two vectors of rows at a time, so that four independent sums are in flight (a
// single sum of K multiply-adds is a chain of K latencies) and each load of U feeds two columns.
template <int K>
void update_chunk(Eigen::Ref<Eigen::MatrixXd>& P, const double* const* u, const double* w, Eigen::Index ldw) {
  const Eigen::Index r = P.rows(), c = P.cols(), body = r / kLanes * kLanes;
  Eigen::Index j = 0;
  for (; j + 1 < c; j += 2) {
    double* p0 = P.col(j).data();
    double* p1 = P.col(j + 1).data();
    Packet w0[K], w1[K];
    for (int q = 0; q < K; ++q) {
      w0[q] = pset1<Packet>(w[q + j * ldw]);
      w1[q] = pset1<Packet>(w[q + (j + 1) * ldw]);
    }
    Eigen::Index i = 0;
    for (; i + 2 * kLanes <= body; i += 2 * kLanes) {
      Packet a0 = ploadu<Packet>(p0 + i), a1 = ploadu<Packet>(p0 + i + kLanes);
      Packet b0 = ploadu<Packet>(p1 + i), b1 = ploadu<Packet>(p1 + i + kLanes);
      for (int q = 0; q < K; ++q) {
        const Packet x = ploadu<Packet>(u[q] + i), y = ploadu<Packet>(u[q] + i + kLanes);
        a0 = pmadd(x, w0[q], a0);
        a1 = pmadd(y, w0[q], a1);
        b0 = pmadd(x, w1[q], b0);
        b1 = pmadd(y, w1[q], b1);
      }
      pstoreu(p0 + i, a0);
      pstoreu(p0 + i + kLanes, a1);
      pstoreu(p1 + i, b0);
      pstoreu(p1 + i + kLanes, b1);
    }
    for (; i < body; i += kLanes) {
      Packet a0 = ploadu<Packet>(p0 + i), b0 = ploadu<Packet>(p1 + i);
      for (int q = 0; q < K; ++q) {
        const Packet x = ploadu<Packet>(u[q] + i);
        a0 = pmadd(x, w0[q], a0);
        b0 = pmadd(x, w1[q], b0);
      }
      pstoreu(p0 + i, a0);
      pstoreu(p1 + i, b0);
    }
    for (; i < r; ++i)
      for (int q = 0; q < K; ++q) {
        p0[i] += u[q][i] * w[q + j * ldw];
        p1[i] += u[q][i] * w[q + (j + 1) * ldw];
      }
  }
  for (; j < c; ++j) {
    double* p = P.col(j).data();
    for (Eigen::Index i = 0; i < r; ++i)
      for (int q = 0; q < K; ++q) p[i] += u[q][i] * w[q + j * ldw];
  }
}

}  // namespace

void thin_products(const Eigen::Ref<const Eigen::MatrixXd>& P, const Eigen::Ref<const Eigen::MatrixXd>& B,
                   const Eigen::Ref<const Eigen::MatrixXd>& Ct, Eigen::Ref<Eigen::MatrixXd> U,
                   Eigen::Ref<Eigen::MatrixXd> W) {
  eigen_assert(B.rows() == P.cols() && Ct.rows() == P.rows() && B.cols() == Ct.cols());
  eigen_assert(U.rows() == P.rows() && U.cols() == B.cols() && W.rows() == B.cols() && W.cols() == P.cols());
  const Eigen::Index k = B.cols();
  // Element j of B's column q is b[q][j]: B_j,: is read as K scalars, one per column pointer.
  for (Eigen::Index q0 = 0; q0 < k; q0 += 3) {
    const int kk = static_cast<int>(std::min<Eigen::Index>(3, k - q0));
    const double* b[3];
    const double* ct[3];
    double* u[3];
    for (int q = 0; q < kk; ++q) {
      b[q] = B.col(q0 + q).data();
      ct[q] = Ct.col(q0 + q).data();
      u[q] = U.col(q0 + q).data();
    }
    double* w = W.data() + q0;
    const Eigen::Index ldw = W.outerStride();
    if (kk == 3)
      products_chunk<3>(P, b, ct, u, w, ldw);
    else if (kk == 2)
      products_chunk<2>(P, b, ct, u, w, ldw);
    else
      products_chunk<1>(P, b, ct, u, w, ldw);
  }
}

void thin_update(Eigen::Ref<Eigen::MatrixXd> P, const Eigen::Ref<const Eigen::MatrixXd>& U,
                 const Eigen::Ref<const Eigen::MatrixXd>& W) {
  eigen_assert(U.rows() == P.rows() && W.cols() == P.cols() && U.cols() == W.rows());
  const Eigen::Index k = U.cols();
  for (Eigen::Index q0 = 0; q0 < k; q0 += 8) {
    const int kk = static_cast<int>(std::min<Eigen::Index>(8, k - q0));
    const double* u[8];
    for (int q = 0; q < kk; ++q) u[q] = U.col(q0 + q).data();
    const double* w = W.data() + q0;
    const Eigen::Index ldw = W.outerStride();
    switch (kk) {
      case 1:
        update_chunk<1>(P, u, w, ldw);
        break;
      case 2:
        update_chunk<2>(P, u, w, ldw);
        break;
      case 3:
        update_chunk<3>(P, u, w, ldw);
        break;
      case 4:
        update_chunk<4>(P, u, w, ldw);
        break;
      case 5:
        update_chunk<5>(P, u, w, ldw);
        break;
      case 6:
        update_chunk<6>(P, u, w, ldw);
        break;
      case 7:
        update_chunk<7>(P, u, w, ldw);
        break;
      default:
        update_chunk<8>(P, u, w, ldw);
        break;
    }
  }
}

}  // namespace gf
