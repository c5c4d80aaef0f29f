#include "librender/view_selection.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <optional>
#include <unordered_map>

#include "libmesh/error.h"
#include "libmesh/image_io.h"

// GCC 12 reports -Wmaybe-uninitialized inside Boost.Graph's edge iterators
// (their boost::optional storage) when the max-flow is inlined; a false
// positive in the library's code, silenced for its headers only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <boost/graph/adjacency_list.hpp>
#include <boost/graph/boykov_kolmogorov_max_flow.hpp>
#pragma GCC diagnostic pop

namespace meshloc::render {
namespace {

using mesh::Vec3f;

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Gray image and its Sobel gradient magnitude in gray levels per pixel (the
// Sobel kernels sum |weights| to 8 per axis, hence the division), border
// pixels clamped.
std::vector<float> GradientMagnitude(const mesh::ImageU8& image) {
  const int w = image.width;
  const int h = image.height;
  std::vector<float> gray(size_t(w) * h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const int c = image.channels;
      const uint8_t* p = &image.at(x, y, 0);
      gray[size_t(y) * w + x] = c >= 3 ? 0.299f * p[0] + 0.587f * p[1] + 0.114f * p[2] : p[0];
    }
  }
  std::vector<float> grad(gray.size());
  auto g = [&](int x, int y) { return gray[size_t(std::clamp(y, 0, h - 1)) * w + std::clamp(x, 0, w - 1)]; };
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const float gx =
          (g(x + 1, y - 1) + 2 * g(x + 1, y) + g(x + 1, y + 1)) - (g(x - 1, y - 1) + 2 * g(x - 1, y) + g(x - 1, y + 1));
      const float gy =
          (g(x - 1, y + 1) + 2 * g(x, y + 1) + g(x + 1, y + 1)) - (g(x - 1, y - 1) + 2 * g(x, y - 1) + g(x + 1, y - 1));
      grad[size_t(y) * w + x] = std::sqrt(gx * gx + gy * gy) / 8.0f;
    }
  }
  return grad;
}

// True when nothing lies between the camera centre and `point` (up to a
// relative depth tolerance of 1e-4, so the face the point lies on does not
// occlude it).
bool Unoccluded(RTCScene scene, const Vec3f& center, const Vec3f& point) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray;
  const Vec3f d = point - center;
  ray.org_x = center.x();
  ray.org_y = center.y();
  ray.org_z = center.z();
  ray.dir_x = d.x();
  ray.dir_y = d.y();
  ray.dir_z = d.z();
  ray.tnear = 0.0f;
  ray.tfar = 1.0f - 1e-4f;  // t is in units of d: the point sits at t = 1
  ray.time = 0.0f;
  ray.mask = kRayMaskAll;
  ray.id = 0;
  ray.flags = 0;
  rtcOccluded1(scene, &context, &ray);
  return ray.tfar >= 0.0f;  // rtcOccluded sets tfar to -inf on a hit
}

struct ViewStats {
  uint64_t occluded = 0;
  uint64_t rays = 0;
};

// A photo's pose and camera, prepared for projecting many faces.
struct ViewGeometry {
  explicit ViewGeometry(const TextureView& view)
      : camera(view.camera),
        rotation(view.cam_from_world.rotation.toRotationMatrix()),
        translation(view.cam_from_world.translation),
        center(CameraCenter(view.cam_from_world).cast<float>()),
        width(static_cast<double>(view.camera.width)),
        height(static_cast<double>(view.camera.height)) {}

  std::optional<Eigen::Vector2d> Project(const Vec3f& x) const {
    return camera.ProjectPoint(rotation * x.cast<double>() + translation);
  }

  const Camera& camera;
  Eigen::Matrix3d rotation;
  Eigen::Vector3d translation;
  Vec3f center;
  double width;
  double height;
};

// True when `point` on a face of normal `n` is seen within the angle limit:
// in front of the face, cos(angle to the camera centre) >= cos_max.
bool Facing(const Vec3f& n, const Vec3f& point, const Vec3f& center, double cos_max) {
  const Vec3f to_camera = center - point;
  const float dist = to_camera.norm();
  return dist > 0.0f && n.dot(to_camera) >= cos_max * dist;
}

// The geometric part of the candidate test (file comment): facing the
// camera within the angle, all corners projected inside the image (at least
// border_px from its border, returned in px), not degenerate in the image,
// and unoccluded at the four sample points.
bool SeesWhole(const Scene& scene,
               const ViewGeometry& view,
               uint32_t f,
               const ViewSelectionOptions& options,
               Eigen::Vector2d px[3],
               ViewStats* stats) {
  const mesh::Mesh& m = scene.mesh();
  const mesh::Face& face = m.faces[f];
  const Vec3f n = scene.FaceNormal(f);
  if (n.squaredNorm() < 0.5f) return false;
  const Vec3f& p0 = m.positions[face[0]];
  const Vec3f& p1 = m.positions[face[1]];
  const Vec3f& p2 = m.positions[face[2]];
  const Vec3f centroid = (p0 + p1 + p2) / 3.0f;
  const double cos_max = std::cos(options.max_view_angle_deg * std::numbers::pi / 180.0);
  if (!Facing(n, centroid, view.center, cos_max)) return false;
  const double border = options.border_px;
  for (int k = 0; k < 3; ++k) {
    const auto p = view.Project(m.positions[face[k]]);
    if (!p.has_value() || p->x() < border || p->y() < border || p->x() > view.width - border ||
        p->y() > view.height - border) {
      return false;
    }
    px[k] = *p;
  }
  const double area2 = (px[1] - px[0]).x() * (px[2] - px[0]).y() - (px[1] - px[0]).y() * (px[2] - px[0]).x();
  if (std::abs(area2) < 1e-12) return false;
  // Occlusion: centroid and the corners moved 10 % towards it.
  bool visible = Unoccluded(scene.rtc_scene(), view.center, centroid);
  stats->rays += 1;
  for (int k = 0; k < 3 && visible; ++k) {
    visible =
        Unoccluded(scene.rtc_scene(), view.center, m.positions[face[k]] + 0.1f * (centroid - m.positions[face[k]]));
    stats->rays += 1;
  }
  if (!visible) ++stats->occluded;
  return visible;
}

// How a face is seen by one photo when not whole: -1 when none of its ten
// sample points is seen (file comment; inside the image less `margin` px
// on every side), else its longest projected edge in pixels (infinite when
// a corner does not project, e.g. behind the camera).
double SeenInPart(
    const Scene& scene, const ViewGeometry& view, uint32_t f, double cos_max, double margin, ViewStats* stats) {
  const mesh::Mesh& m = scene.mesh();
  const mesh::Face& face = m.faces[f];
  const Vec3f n = scene.FaceNormal(f);
  if (n.squaredNorm() < 0.5f) return -1.0;
  const Vec3f corner[3] = {m.positions[face[0]], m.positions[face[1]], m.positions[face[2]]};
  const Vec3f centroid = (corner[0] + corner[1] + corner[2]) / 3.0f;
  // Cheap rejections first: facing away at every corner (a plane: then at
  // every point), or a projection entirely beside the image.
  bool any_facing = false;
  for (const Vec3f& c : corner) any_facing = any_facing || Facing(n, c, view.center, cos_max);
  if (!any_facing) return -1.0;
  double size = 0.0;
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector2d hi = -lo;
  Eigen::Vector2d px[3];
  bool all_projected = true;
  for (int k = 0; k < 3; ++k) {
    const auto p = view.Project(corner[k]);
    if (!p.has_value()) {
      all_projected = false;
      break;
    }
    px[k] = *p;
    lo = lo.cwiseMin(*p);
    hi = hi.cwiseMax(*p);
  }
  if (all_projected) {
    if (hi.x() < 0 || hi.y() < 0 || lo.x() > view.width || lo.y() > view.height) return -1.0;
    for (int k = 0; k < 3; ++k) size = std::max(size, (px[(k + 1) % 3] - px[k]).norm());
  } else {
    size = std::numeric_limits<double>::infinity();
  }
  for (int i = 0; i <= 3; ++i) {
    for (int j = 0; i + j <= 3; ++j) {
      const float b1 = i / 3.0f;
      const float b2 = j / 3.0f;
      Vec3f point = (1.0f - b1 - b2) * corner[0] + b1 * corner[1] + b2 * corner[2];
      point += 0.05f * (centroid - point);
      if (!Facing(n, point, view.center, cos_max)) continue;
      const auto p = view.Project(point);
      if (!p.has_value() || p->x() < margin || p->y() < margin || p->x() > view.width - margin ||
          p->y() > view.height - margin) {
        continue;
      }
      stats->rays += 1;
      if (Unoccluded(scene.rtc_scene(), view.center, point)) return size;
    }
  }
  return -1.0;
}

std::vector<ViewCandidate> CandidatesOfView(const Scene& scene,
                                            const TextureView& view,
                                            const ViewSelectionOptions& options,
                                            ViewStats* stats) {
  const mesh::ImageU8 image = mesh::ReadImageU8(view.path);
  const Camera& camera = view.camera;
  ThrowUnless(uint64_t(image.width) == camera.width && uint64_t(image.height) == camera.height,
              {view.path, -1, "image " + view.name},
              "image is " + std::to_string(image.width) + "x" + std::to_string(image.height) + " but its camera is " +
                  std::to_string(camera.width) + "x" + std::to_string(camera.height));
  const std::vector<float> grad = GradientMagnitude(image);
  const mesh::Mesh& m = scene.mesh();
  const ViewGeometry geometry(view);
  const int w = image.width;
  const int h = image.height;
  std::vector<ViewCandidate> out;
  for (uint32_t f = 0; f < m.NumFaces(); ++f) {
    Eigen::Vector2d px[3];
    if (!SeesWhole(scene, geometry, f, options, px, stats)) continue;
    const double area2 = (px[1] - px[0]).x() * (px[2] - px[0]).y() - (px[1] - px[0]).y() * (px[2] - px[0]).x();
    // Pixel centres inside the projected triangle (edge functions with the
    // triangle's orientation).
    const double sign = area2 > 0 ? 1.0 : -1.0;
    const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({px[0].x(), px[1].x(), px[2].x()}) - 0.5)));
    const int x1 = std::min(w - 1, static_cast<int>(std::floor(std::max({px[0].x(), px[1].x(), px[2].x()}) - 0.5)));
    const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({px[0].y(), px[1].y(), px[2].y()}) - 0.5)));
    const int y1 = std::min(h - 1, static_cast<int>(std::floor(std::max({px[0].y(), px[1].y(), px[2].y()}) - 0.5)));
    double grad_sum = 0.0;
    Eigen::Vector3d color_sum = Eigen::Vector3d::Zero();
    int covered = 0;
    auto edge = [&](int a, int b, double x, double y) {
      return sign * ((px[b].x() - px[a].x()) * (y - px[a].y()) - (px[b].y() - px[a].y()) * (x - px[a].x()));
    };
    const int channels = image.channels;
    auto add_pixel = [&](int x, int y) {
      grad_sum += grad[size_t(y) * w + x];
      for (int c = 0; c < 3; ++c) color_sum[c] += image.at(x, y, channels >= 3 ? c : 0);
      ++covered;
    };
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const double cx = x + 0.5;
        const double cy = y + 0.5;
        if (edge(0, 1, cx, cy) >= 0 && edge(1, 2, cx, cy) >= 0 && edge(2, 0, cx, cy) >= 0) add_pixel(x, y);
      }
    }
    if (covered == 0) {  // smaller than a pixel: the pixel under its centroid
      const Eigen::Vector2d c = (px[0] + px[1] + px[2]) / 3.0;
      add_pixel(std::clamp(static_cast<int>(c.x()), 0, w - 1), std::clamp(static_cast<int>(c.y()), 0, h - 1));
    }
    ViewCandidate candidate;
    candidate.face = f;
    candidate.projected_area = static_cast<float>(std::abs(area2) / 2.0);
    candidate.quality = static_cast<float>(candidate.projected_area * (grad_sum / covered + options.gradient_floor));
    candidate.mean_color = (color_sum / covered).cast<float>();
    if (candidate.quality > 0.0f) out.push_back(candidate);
  }
  return out;
}

// ---- Alpha-expansion with Boykov-Kolmogorov max-flow ----

using Traits = boost::adjacency_list_traits<boost::vecS, boost::vecS, boost::directedS>;
struct FlowVertex {
  boost::default_color_type color = boost::white_color;
  int64_t distance = 0;
  Traits::edge_descriptor predecessor;
};
struct FlowEdge {
  int64_t capacity = 0;
  int64_t residual = 0;
  Traits::edge_descriptor reverse;
};
using FlowGraph = boost::adjacency_list<boost::vecS, boost::vecS, boost::directedS, FlowVertex, FlowEdge>;

void AddFlowEdge(FlowGraph* g, size_t u, size_t v, int64_t capacity, int64_t reverse_capacity) {
  const auto e = boost::add_edge(u, v, *g).first;
  const auto r = boost::add_edge(v, u, *g).first;
  (*g)[e].capacity = capacity;
  (*g)[r].capacity = reverse_capacity;
  (*g)[e].reverse = r;
  (*g)[r].reverse = e;
}

// Costs in fixed point so that the max-flow is exact and reproducible.
constexpr double kCostScale = 1 << 20;
constexpr int64_t kForbidden = std::numeric_limits<int64_t>::max() / 4;

class ExpansionSolver {
 public:
  ExpansionSolver(size_t num_faces,
                  const std::vector<FaceEdge>& edges,
                  const std::vector<std::vector<ViewCandidate>>& candidates,
                  double smoothness_weight)
      : num_faces_(num_faces), candidates_(candidates) {
    potts_ = static_cast<int64_t>(std::llround(smoothness_weight * kCostScale));
    untextured_ = static_cast<int64_t>(std::llround(kUntexturedCost * kCostScale));
    // Adjacency (CSR), one entry per shared edge.
    adj_offsets_.assign(num_faces + 1, 0);
    for (const FaceEdge& e : edges) {
      ++adj_offsets_[e.f0 + 1];
      ++adj_offsets_[e.f1 + 1];
    }
    for (size_t f = 0; f < num_faces; ++f) adj_offsets_[f + 1] += adj_offsets_[f];
    adj_.resize(adj_offsets_.back());
    std::vector<size_t> fill(adj_offsets_.begin(), adj_offsets_.end() - 1);
    for (const FaceEdge& e : edges) {
      adj_[fill[e.f0]++] = e.f1;
      adj_[fill[e.f1]++] = e.f0;
    }
    // Data costs per face (CSR over views, ascending view index).
    std::vector<float> best(num_faces, 0.0f);
    for (const auto& list : candidates) {
      for (const ViewCandidate& c : list) best[c.face] = std::max(best[c.face], c.quality);
    }
    data_offsets_.assign(num_faces + 1, 0);
    for (const auto& list : candidates) {
      for (const ViewCandidate& c : list) ++data_offsets_[c.face + 1];
    }
    for (size_t f = 0; f < num_faces; ++f) data_offsets_[f + 1] += data_offsets_[f];
    data_.resize(data_offsets_.back());
    fill.assign(data_offsets_.begin(), data_offsets_.end() - 1);
    for (size_t v = 0; v < candidates.size(); ++v) {
      for (const ViewCandidate& c : candidates[v]) {
        const double cost = 1.0 - static_cast<double>(c.quality) / best[c.face] + c.penalty;
        data_[fill[c.face]++] = {static_cast<int32_t>(v), static_cast<int64_t>(std::llround(cost * kCostScale))};
      }
    }
    // Start from each face's best view.
    labels_.assign(num_faces, -1);
    for (size_t f = 0; f < num_faces; ++f) {
      int64_t lowest = untextured_;
      for (size_t i = data_offsets_[f]; i < data_offsets_[f + 1]; ++i) {
        if (data_[i].second < lowest) {
          lowest = data_[i].second;
          labels_[f] = data_[i].first;
        }
      }
    }
    node_of_.assign(num_faces, -1);
  }

  int64_t Data(size_t f, int32_t label) const {
    if (label < 0) return untextured_;
    // Candidates are few per face: a linear scan beats a search.
    for (size_t i = data_offsets_[f]; i < data_offsets_[f + 1]; ++i) {
      if (data_[i].first == label) return data_[i].second;
    }
    return kForbidden;
  }
  int64_t Pair(int32_t a, int32_t b) const { return a == b ? 0 : potts_; }

  int64_t Energy() const {
    int64_t e = 0;
    for (size_t f = 0; f < num_faces_; ++f) {
      e += Data(f, labels_[f]);
      for (size_t i = adj_offsets_[f]; i < adj_offsets_[f + 1]; ++i) {
        if (adj_[i] > f) e += Pair(labels_[f], labels_[adj_[i]]);
      }
    }
    return e;
  }

  // One expansion move towards `alpha` (-1 = untextured); returns the
  // energy change (<= 0) and applies the move when it lowers the energy.
  int64_t Expand(int32_t alpha) {
    active_.clear();
    if (alpha < 0) {
      for (uint32_t f = 0; f < num_faces_; ++f) {
        if (labels_[f] != alpha) active_.push_back(f);
      }
    } else {
      for (const ViewCandidate& c : candidates_[alpha]) {
        if (labels_[c.face] != alpha) active_.push_back(c.face);
      }
    }
    if (active_.empty()) return 0;
    for (size_t i = 0; i < active_.size(); ++i) node_of_[active_[i]] = static_cast<int32_t>(i);
    const size_t n = active_.size();
    std::vector<int64_t> e0(n), e1(n);  // cost of keeping / of taking alpha
    FlowGraph g(n + 2);
    const size_t source = n;
    const size_t sink = n + 1;
    auto add_unary = [&](size_t p, int64_t delta) {  // delta added to E(x_p = 1) - E(x_p = 0)
      if (delta > 0) {
        e1[p] += delta;
      } else {
        e0[p] -= delta;
      }
    };
    for (size_t p = 0; p < n; ++p) {
      const uint32_t f = active_[p];
      e0[p] += Data(f, labels_[f]);
      e1[p] += Data(f, alpha);
      for (size_t i = adj_offsets_[f]; i < adj_offsets_[f + 1]; ++i) {
        const uint32_t h = adj_[i];
        const int32_t q = node_of_[h];
        if (q < 0) {
          e0[p] += Pair(labels_[f], labels_[h]);
          e1[p] += Pair(alpha, labels_[h]);
        } else if (static_cast<size_t>(q) > p) {
          // E(0,0) = A, E(0,1) = B, E(1,0) = C, E(1,1) = 0 (Kolmogorov and
          // Zabih 2004): A + (C - A) x_p - C x_q + (B + C - A)(1 - x_p) x_q.
          const int64_t a = Pair(labels_[f], labels_[h]);
          const int64_t b = Pair(labels_[f], alpha);
          const int64_t c = Pair(alpha, labels_[h]);
          add_unary(p, c - a);
          add_unary(static_cast<size_t>(q), -c);
          AddFlowEdge(&g, p, static_cast<size_t>(q), b + c - a, 0);
        }
      }
    }
    // x_p = 1 (take alpha) <=> p on the sink side: s->p is cut then.
    for (size_t p = 0; p < n; ++p) {
      const int64_t low = std::min(e0[p], e1[p]);
      AddFlowEdge(&g, source, p, e1[p] - low, 0);
      AddFlowEdge(&g, p, sink, e0[p] - low, 0);
    }
    boost::boykov_kolmogorov_max_flow(g,
                                      boost::get(&FlowEdge::capacity, g),
                                      boost::get(&FlowEdge::residual, g),
                                      boost::get(&FlowEdge::reverse, g),
                                      boost::get(&FlowVertex::predecessor, g),
                                      boost::get(&FlowVertex::color, g),
                                      boost::get(&FlowVertex::distance, g),
                                      boost::get(boost::vertex_index, g),
                                      source,
                                      sink);
    // The energy change of the move, from the faces that change.
    std::vector<uint8_t> take(n);
    for (size_t p = 0; p < n; ++p) take[p] = g[p].color != boost::black_color && e1[p] < kForbidden;
    int64_t delta = 0;
    for (size_t p = 0; p < n; ++p) {
      if (!take[p]) continue;
      const uint32_t f = active_[p];
      delta += Data(f, alpha) - Data(f, labels_[f]);
      for (size_t i = adj_offsets_[f]; i < adj_offsets_[f + 1]; ++i) {
        const uint32_t h = adj_[i];
        const int32_t q = node_of_[h];
        const bool h_takes = q >= 0 && take[q];
        if (h_takes && h < f) continue;  // counted from the other side
        const int32_t h_new = h_takes ? alpha : labels_[h];
        delta += Pair(alpha, h_new) - Pair(labels_[f], labels_[h]);
      }
    }
    if (delta < 0) {
      for (size_t p = 0; p < n; ++p) {
        if (take[p]) labels_[active_[p]] = alpha;
      }
    }
    for (uint32_t f : active_) node_of_[f] = -1;
    return std::min<int64_t>(delta, 0);
  }

  const std::vector<int32_t>& labels() const { return labels_; }

 private:
  size_t num_faces_;
  const std::vector<std::vector<ViewCandidate>>& candidates_;
  int64_t potts_ = 0;
  int64_t untextured_ = 0;
  std::vector<size_t> adj_offsets_;
  std::vector<uint32_t> adj_;
  std::vector<size_t> data_offsets_;
  std::vector<std::pair<int32_t, int64_t>> data_;
  std::vector<int32_t> labels_;
  std::vector<int32_t> node_of_;
  std::vector<uint32_t> active_;
};

}  // namespace

std::vector<FaceEdge> InteriorEdges(const mesh::Mesh& mesh) {
  struct HalfEdge {
    uint32_t v0, v1, face;
  };
  std::vector<HalfEdge> half;
  half.reserve(mesh.NumFaces() * 3);
  for (uint32_t f = 0; f < mesh.NumFaces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = mesh.faces[f][k];
      const uint32_t b = mesh.faces[f][(k + 1) % 3];
      if (a != b) half.push_back({std::min(a, b), std::max(a, b), f});
    }
  }
  std::sort(half.begin(), half.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return std::tie(x.v0, x.v1, x.face) < std::tie(y.v0, y.v1, y.face);
  });
  std::vector<FaceEdge> edges;
  for (size_t i = 0; i < half.size();) {
    size_t j = i;
    while (j < half.size() && half[j].v0 == half[i].v0 && half[j].v1 == half[i].v1) ++j;
    for (size_t a = i; a < j; ++a) {
      for (size_t b = a + 1; b < j; ++b) {
        if (half[a].face != half[b].face) edges.push_back({half[i].v0, half[i].v1, half[a].face, half[b].face});
      }
    }
    i = j;
  }
  return edges;
}

void ViewSelectionOptions::Check() const {
  ThrowUnless(std::isfinite(max_view_angle_deg) && max_view_angle_deg > 0 && max_view_angle_deg < 90,
              {"", -1, "max_view_angle_deg"},
              "must be in (0, 90)");
  ThrowUnless(std::isfinite(gradient_floor) && gradient_floor >= 0, {"", -1, "gradient_floor"}, "must be >= 0");
  ThrowUnless(std::isfinite(border_px) && border_px >= 0, {"", -1, "border_px"}, "must be >= 0");
  ThrowUnless(std::isfinite(smoothness_weight) && smoothness_weight >= 0 && smoothness_weight <= 1e3,
              {"", -1, "smoothness_weight"},
              "must be in [0, 1000]");
  ThrowUnless(max_split_levels >= 0 && max_split_levels <= 16, {"", -1, "max_split_levels"}, "must be in [0, 16]");
  ThrowUnless(std::isfinite(min_split_px) && min_split_px > 0, {"", -1, "min_split_px"}, "must be > 0");
  ThrowUnless(std::isfinite(min_clip_px) && min_clip_px > 0, {"", -1, "min_clip_px"}, "must be > 0");
  ThrowUnless(max_cycles >= 1, {"", -1, "max_cycles"}, "must be >= 1");
  ThrowUnless(std::isfinite(outlier_threshold) && outlier_threshold > 0, {"", -1, "outlier_threshold"}, "must be > 0");
  ThrowUnless(std::isfinite(consistency_weight) && consistency_weight >= 0 && consistency_weight <= 100,
              {"", -1, "consistency_weight"},
              "must be in [0, 100]");
  ThrowUnless(std::isfinite(parallax_weight) && parallax_weight >= 0 && parallax_weight <= 100,
              {"", -1, "parallax_weight"},
              "must be in [0, 100]");
  ThrowUnless(std::isfinite(consistency_sigma) && consistency_sigma > 0,
              {"", -1, "consistency_sigma"},
              "must be > 0 (gray levels)");
  ThrowUnless(std::isfinite(consistency_cap) && consistency_cap > 0 && consistency_cap <= 100,
              {"", -1, "consistency_cap"},
              "must be in (0, 100]");
  ThrowUnless(num_threads >= 0, {"", -1, "num_threads"}, "must be >= 0 (0 = all cores)");
}

Json ViewSelectionOptions::ToJson() const {
  return Json{{"max_view_angle_deg", max_view_angle_deg},
              {"gradient_floor", gradient_floor},
              {"border_px", border_px},
              {"max_split_levels", max_split_levels},
              {"min_split_px", min_split_px},
              {"clip_at_photo_borders", clip_at_photo_borders},
              {"min_clip_px", min_clip_px},
              {"smoothness_weight", smoothness_weight},
              {"max_cycles", max_cycles},
              {"consistency_weight", consistency_weight},
              {"consistency_sigma", consistency_sigma},
              {"consistency_cap", consistency_cap},
              {"parallax_weight", parallax_weight},
              {"normalize_gain", normalize_gain},
              {"outlier_rejection", outlier_rejection},
              {"outlier_threshold", outlier_threshold}};
}

Json ViewSelectionReport::ToJson() const {
  return Json{{"input_faces", input_faces},
              {"split_levels", split_levels},
              {"clipped_faces", clipped_faces},
              {"refined_faces", refined_faces},
              {"seen_faces", seen_faces},
              {"seen_whole_faces", seen_whole_faces},
              {"seen_area", seen_area},
              {"seen_whole_area", seen_whole_area},
              {"refine_seconds", refine_seconds},
              {"num_views", num_views},
              {"num_faces", num_faces},
              {"num_candidates", num_candidates},
              {"occluded_candidates", occluded_candidates},
              {"outliers_rejected", outliers_rejected},
              {"inconsistent_candidates", inconsistent_candidates},
              {"mean_penalty", mean_penalty},
              {"min_gain", min_gain},
              {"max_gain", max_gain},
              {"untextured_faces", untextured_faces},
              {"occlusion_rays", occlusion_rays},
              {"initial_energy", initial_energy},
              {"final_energy", final_energy},
              {"cycles", cycles},
              {"candidates_seconds", candidates_seconds},
              {"optimize_seconds", optimize_seconds}};
}

std::vector<std::vector<ViewCandidate>> ComputeViewCandidates(const Scene& scene,
                                                              const std::vector<TextureView>& views,
                                                              const ViewSelectionOptions& options,
                                                              ViewSelectionReport* report,
                                                              const ProgressCallback& progress) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  for (const TextureView& view : views) view.camera.Check(view.name);
  std::vector<std::vector<ViewCandidate>> candidates(views.size());
  std::vector<ViewStats> stats(views.size());
  std::atomic<uint64_t> done{0};
  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(size_t{0}, views.size(), [&](size_t v) {
      candidates[v] = CandidatesOfView(scene, views[v], options, &stats[v]);
      const uint64_t now = ++done;
      if (progress) progress(now, views.size());
    });
  });
  if (report != nullptr) {
    report->num_views = views.size();
    report->num_faces = scene.mesh().NumFaces();
    report->num_candidates = 0;
    report->occluded_candidates = 0;
    report->occlusion_rays = 0;
    for (size_t v = 0; v < views.size(); ++v) {
      report->num_candidates += candidates[v].size();
      report->occluded_candidates += stats[v].occluded;
      report->occlusion_rays += stats[v].rays;
    }
    report->candidates_seconds = SecondsSince(start);
  }
  return candidates;
}

void RejectOutlierViews(size_t num_faces,
                        const ViewSelectionOptions& options,
                        std::vector<std::vector<ViewCandidate>>* candidates,
                        ViewSelectionReport* report) {
  options.Check();
  // Per face, its (view, position in that view's list).
  std::vector<std::vector<std::pair<uint32_t, uint32_t>>> by_face(num_faces);
  for (size_t v = 0; v < candidates->size(); ++v) {
    const auto& list = (*candidates)[v];
    for (size_t i = 0; i < list.size(); ++i) {
      by_face[list[i].face].push_back({static_cast<uint32_t>(v), static_cast<uint32_t>(i)});
    }
  }
  std::vector<std::vector<uint8_t>> drop(candidates->size());
  for (size_t v = 0; v < candidates->size(); ++v) drop[v].assign((*candidates)[v].size(), 0);
  uint64_t rejected = 0;
  for (size_t f = 0; f < num_faces; ++f) {
    const auto& views = by_face[f];
    // A covariance needs more samples than dimensions.
    if (views.size() <= 3) continue;
    std::vector<Eigen::Vector3d> colors;
    for (auto [v, i] : views) colors.push_back((*candidates)[v][i].mean_color.cast<double>() / 255.0);
    // Mean-shift with a Gaussian kernel of the (weighted) covariance,
    // started from all views: the outliers' weights fall each round, so the
    // fit converges onto the consistent majority.
    std::vector<double> weight(colors.size(), 1.0);
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    Eigen::Matrix3d cov = Eigen::Matrix3d::Identity();
    for (int round = 0; round < 20; ++round) {
      double total = 0.0;
      Eigen::Vector3d next_mean = Eigen::Vector3d::Zero();
      for (size_t k = 0; k < colors.size(); ++k) {
        next_mean += weight[k] * colors[k];
        total += weight[k];
      }
      if (!(total > 1e-12)) break;
      next_mean /= total;
      Eigen::Matrix3d next_cov = Eigen::Matrix3d::Zero();
      for (size_t k = 0; k < colors.size(); ++k) {
        next_cov += weight[k] * (colors[k] - next_mean) * (colors[k] - next_mean).transpose();
      }
      // A floor of (1/255)^2 per channel: the quantization of 8-bit colors.
      next_cov = next_cov / total + Eigen::Matrix3d::Identity() * (1.0 / (255.0 * 255.0));
      const bool converged = round > 0 && (next_mean - mean).norm() < 1e-6;
      mean = next_mean;
      cov = next_cov;
      if (converged) break;
      const Eigen::Matrix3d inverse = cov.inverse();
      for (size_t k = 0; k < colors.size(); ++k) {
        const Eigen::Vector3d d = colors[k] - mean;
        weight[k] = std::exp(-0.5 * d.dot(inverse * d));
      }
    }
    const Eigen::Matrix3d inverse = cov.inverse();
    const double norm = 1.0 / std::sqrt(std::pow(2.0 * std::numbers::pi, 3) * cov.determinant());
    std::vector<std::pair<uint32_t, uint32_t>> inliers;
    for (size_t k = 0; k < colors.size(); ++k) {
      const Eigen::Vector3d d = colors[k] - mean;
      if (norm * std::exp(-0.5 * d.dot(inverse * d)) >= options.outlier_threshold) inliers.push_back(views[k]);
    }
    // Keep everything when nothing is consistent (no majority to trust).
    if (inliers.empty()) continue;
    if (inliers.size() == by_face[f].size()) continue;
    std::sort(inliers.begin(), inliers.end());
    for (auto vi : by_face[f]) {
      if (!std::binary_search(inliers.begin(), inliers.end(), vi)) {
        drop[vi.first][vi.second] = 1;
        ++rejected;
      }
    }
  }
  for (size_t v = 0; v < candidates->size(); ++v) {
    auto& list = (*candidates)[v];
    size_t out = 0;
    for (size_t i = 0; i < list.size(); ++i) {
      if (!drop[v][i]) list[out++] = list[i];
    }
    list.resize(out);
  }
  if (report != nullptr) report->outliers_rejected = rejected;
}

namespace {

// The parallax penalties (ViewSelectionOptions::parallax_weight), added to
// the candidates' penalties.
void AddParallaxPenalties(const mesh::Mesh& mesh,
                          const std::vector<TextureView>& views,
                          const ViewSelectionOptions& options,
                          std::vector<std::vector<ViewCandidate>>* candidates) {
  const size_t nf = mesh.NumFaces();
  std::vector<Vec3f> normal(nf), centroid(nf);
  for (size_t f = 0; f < nf; ++f) {
    const mesh::Face& face = mesh.faces[f];
    const Vec3f& p0 = mesh.positions[face[0]];
    const Vec3f n = (mesh.positions[face[1]] - p0).cross(mesh.positions[face[2]] - p0);
    normal[f] = n.squaredNorm() > 0 ? Vec3f(n.normalized()) : Vec3f::Zero();
    centroid[f] = (p0 + mesh.positions[face[1]] + mesh.positions[face[2]]) / 3.0f;
  }
  std::vector<Vec3f> centers;
  for (const TextureView& view : views) centers.push_back(CameraCenter(view.cam_from_world).cast<float>());
  // t = tan(theta) u: the direction to the camera projected into the face's
  // plane, divided by its normal component.
  auto offset = [&](size_t v, uint32_t f) {
    const Vec3f d = centers[v] - centroid[f];
    const float along = std::max(d.dot(normal[f]), 1e-3f * d.norm());
    return Vec3f((d - d.dot(normal[f]) * normal[f]) / along);
  };
  std::vector<Vec3f> sum(nf, Vec3f::Zero());
  std::vector<uint32_t> count(nf, 0);
  for (size_t v = 0; v < candidates->size(); ++v) {
    for (const ViewCandidate& c : (*candidates)[v]) {
      sum[c.face] += offset(v, c.face);
      ++count[c.face];
    }
  }
  for (size_t v = 0; v < candidates->size(); ++v) {
    for (ViewCandidate& c : (*candidates)[v]) {
      const Vec3f mean = sum[c.face] / static_cast<float>(count[c.face]);
      c.penalty += static_cast<float>(options.parallax_weight * (offset(v, c.face) - mean).norm());
    }
  }
}

}  // namespace

std::vector<Eigen::Vector3f> ScoreCandidates(const mesh::Mesh& mesh,
                                             const std::vector<TextureView>& views,
                                             const ViewSelectionOptions& options,
                                             std::vector<std::vector<ViewCandidate>>* candidates,
                                             ViewSelectionReport* report) {
  options.Check();
  ThrowUnless(candidates->size() == views.size(), {"", -1, "candidates"}, "one list per view expected");
  std::vector<Eigen::Vector3f> gains(candidates->size(), Eigen::Vector3f::Ones());
  for (auto& list : *candidates) {
    for (ViewCandidate& c : list) c.penalty = 0.0f;
  }
  if (options.parallax_weight > 0) AddParallaxPenalties(mesh, views, options, candidates);
  if (!mesh.HasColors()) return gains;
  auto reference = [&](uint32_t f) {
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    for (int k = 0; k < 3; ++k) {
      const mesh::Rgb8& c = mesh.colors[mesh.faces[f][k]];
      sum += Eigen::Vector3f(c[0], c[1], c[2]);
    }
    return Eigen::Vector3f(sum / 3.0f);
  };
  // Colors darker than this (gray levels) say little about a ratio.
  constexpr float kMinLevel = 8.0f;
  // A photo's gain is only estimated from at least this many faces (else 1).
  constexpr size_t kMinFaces = 16;
  uint64_t inconsistent = 0, pairs = 0;
  double penalty_sum = 0.0;
  double min_gain = 1.0, max_gain = 1.0;
  for (size_t v = 0; v < candidates->size(); ++v) {
    std::vector<ViewCandidate>& list = (*candidates)[v];
    {
      for (int c = 0; c < 3; ++c) {
        std::vector<float> ratios;
        ratios.reserve(list.size());
        for (const ViewCandidate& cand : list) {
          const float r = reference(cand.face)[c];
          if (cand.mean_color[c] >= kMinLevel && r >= kMinLevel) ratios.push_back(r / cand.mean_color[c]);
        }
        if (ratios.size() < kMinFaces) continue;
        // The ratio of sums over the faces whose ratio is within a factor
        // 1.5 of the median: the median alone is robust to the faces where
        // the photo sees something else (what the consistency term is to
        // find) but biased upwards by the noise of small faces' means (a
        // mean of ratios); the sums are not.
        std::nth_element(ratios.begin(), ratios.begin() + ratios.size() / 2, ratios.end());
        const float median = ratios[ratios.size() / 2];
        double sum_reference = 0.0, sum_photo = 0.0;
        for (const ViewCandidate& cand : list) {
          const float r = reference(cand.face)[c];
          const float m = cand.mean_color[c];
          if (m < kMinLevel || r < kMinLevel || r > 1.5f * median * m || 1.5f * r < median * m) continue;
          sum_reference += r;
          sum_photo += m;
        }
        gains[v][c] = static_cast<float>(sum_reference / sum_photo);
        min_gain = std::min(min_gain, double(gains[v][c]));
        max_gain = std::max(max_gain, double(gains[v][c]));
      }
    }
  }
  if (options.consistency_weight > 0) {
    // Per face, the per-channel median of its views' gain-corrected mean
    // colors and its vertex colors' mean (one vote, two when that makes the
    // count odd, so the median is one of the votes and a face seen by one
    // photo is compared with its vertex colors): the consensus a view is
    // compared with. Where the photos agree (the geometry is right) the
    // vertex colors cannot outvote them, so a mesh whose vertex colors are
    // point samples of a finer pattern keeps its textures; where they
    // disagree, the blurred but multi-photo vertex colors decide.
    const size_t nf = mesh.NumFaces();
    std::vector<uint32_t> views_of(nf, 0);
    for (const auto& list : *candidates) {
      for (const ViewCandidate& cand : list) ++views_of[cand.face];
    }
    std::vector<uint32_t> offsets(nf + 1, 0);
    for (size_t f = 0; f < nf; ++f) offsets[f + 1] = offsets[f] + views_of[f] + 1 + views_of[f] % 2;
    std::vector<Eigen::Vector3f> votes(offsets.back());
    std::vector<uint32_t> fill(offsets.begin(), offsets.end() - 1);
    for (uint32_t f = 0; f < nf; ++f) {
      for (uint32_t k = 0; k < 1 + views_of[f] % 2; ++k) votes[fill[f]++] = reference(f);
    }
    for (size_t v = 0; v < candidates->size(); ++v) {
      for (const ViewCandidate& cand : (*candidates)[v]) {
        votes[fill[cand.face]++] = gains[v].cwiseProduct(cand.mean_color);
      }
    }
    std::vector<Eigen::Vector3f> consensus(nf);
    std::vector<float> channel;
    for (size_t f = 0; f < nf; ++f) {
      for (int c = 0; c < 3; ++c) {
        channel.clear();
        for (uint32_t i = offsets[f]; i < offsets[f + 1]; ++i) channel.push_back(votes[i][c]);
        std::nth_element(channel.begin(), channel.begin() + channel.size() / 2, channel.end());
        consensus[f][c] = channel[channel.size() / 2];
      }
    }
    for (size_t v = 0; v < candidates->size(); ++v) {
      for (ViewCandidate& cand : (*candidates)[v]) {
        const Eigen::Vector3f d = gains[v].cwiseProduct(cand.mean_color) - consensus[cand.face];
        const double x = d.squaredNorm() / 3.0 / (options.consistency_sigma * options.consistency_sigma);
        if (x >= options.consistency_cap) ++inconsistent;
        const float penalty = static_cast<float>(options.consistency_weight * std::min(x, options.consistency_cap));
        cand.penalty += penalty;
        penalty_sum += penalty;
        ++pairs;
      }
    }
  }
  if (report != nullptr) {
    report->inconsistent_candidates = inconsistent;
    report->mean_penalty = pairs > 0 ? penalty_sum / pairs : 0.0;
    report->min_gain = min_gain;
    report->max_gain = max_gain;
  }
  return gains;
}

std::vector<int32_t> SelectViews(const mesh::Mesh& mesh,
                                 const std::vector<FaceEdge>& edges,
                                 const std::vector<std::vector<ViewCandidate>>& candidates,
                                 const ViewSelectionOptions& options,
                                 ViewSelectionReport* report) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  ExpansionSolver solver(mesh.NumFaces(), edges, candidates, options.smoothness_weight);
  const int64_t initial = solver.Energy();
  int cycles = 0;
  for (; cycles < options.max_cycles; ++cycles) {
    int64_t gain = 0;
    for (int32_t alpha = 0; alpha < static_cast<int32_t>(candidates.size()); ++alpha) gain += solver.Expand(alpha);
    gain += solver.Expand(-1);
    if (gain == 0) {
      ++cycles;
      break;
    }
  }
  const std::vector<int32_t>& labels = solver.labels();
  if (report != nullptr) {
    report->initial_energy = static_cast<double>(initial) / kCostScale;
    report->final_energy = static_cast<double>(solver.Energy()) / kCostScale;
    report->cycles = cycles;
    report->untextured_faces = static_cast<uint64_t>(std::count(labels.begin(), labels.end(), -1));
    report->optimize_seconds = SecondsSince(start);
  }
  return labels;
}

namespace {

enum class Sight : uint8_t {
  kUnseen,       // no photo sees any of its sample points
  kWhole,        // a photo sees it whole (a candidate geometrically)
  kPartSmall,    // seen only in part, too small to split further
  kPartToSplit,  // seen only in part, large enough to split at midpoints
  kPartToClip,   // seen only in part, to be cut along a photo's border
};

// Where a face is cut along a photo's border: per edge k (corner k to
// corner k + 1), the parameter of the cut point from corner k, or a negative
// value for an edge that is not cut.
struct Cut {
  float t[3] = {-1.0f, -1.0f, -1.0f};
};

// True when `point` of a face of normal `n` is in front of the camera,
// faces it within the angle and projects at least `margin` px inside the
// image.
bool InsideView(const ViewGeometry& view, const Vec3f& n, const Vec3f& point, double cos_max, double margin) {
  if (!Facing(n, point, view.center, cos_max)) return false;
  const auto p = view.Project(point);
  return p.has_value() && p->x() >= margin && p->y() >= margin && p->x() <= view.width - margin &&
         p->y() <= view.height - margin;
}

// The cut of face f along the border of `view`, for a face with one or two
// corners inside it (`in`): on each edge with one end inside, the last
// point inside found by bisection along the edge (the projection need not
// be a pinhole's, and a corner may be behind the camera). Returns false,
// making no cut, when the pieces would be slivers (below).
bool BorderCut(const mesh::Mesh& m,
               const Vec3f& n,
               const ViewGeometry& view,
               uint32_t f,
               const bool in[3],
               double cos_max,
               double margin,
               Cut* cut) {
  for (int k = 0; k < 3; ++k) {
    if (in[k] == in[(k + 1) % 3]) continue;
    const Vec3f a = m.positions[m.faces[f][k]];
    const Vec3f b = m.positions[m.faces[f][(k + 1) % 3]];
    float lo = 0.0f;  // same side as corner k
    float hi = 1.0f;  // same side as corner k + 1
    for (int i = 0; i < 24; ++i) {
      const float mid = 0.5f * (lo + hi);
      (InsideView(view, n, a + mid * (b - a), cos_max, margin) == in[k] ? lo : hi) = mid;
    }
    cut->t[k] = in[k] ? lo : hi;
  }
  // Cut points within 5 % of a corner: the cut passes (nearly) through that
  // corner. Both crossing edges cut properly: cut both (3 pieces). One cut
  // properly and the other's point at the corner opposite it (a corner on
  // the border, e.g. of a piece an earlier cut made): cut that edge only,
  // the line from its point to that corner (2 pieces).
  int proper = 0;
  int proper_edge = -1;
  int near_corner = -1;
  for (int k = 0; k < 3; ++k) {
    if (cut->t[k] < 0.0f) continue;
    if (cut->t[k] >= 0.05f && cut->t[k] <= 0.95f) {
      ++proper;
      proper_edge = k;
    } else {
      near_corner = cut->t[k] < 0.05f ? k : (k + 1) % 3;
      cut->t[k] = -1.0f;
    }
  }
  return proper == 2 || (proper == 1 && near_corner == (proper_edge + 2) % 3);
}

// How the photos see face f (see Sight); `size` of a partial view is the
// face's longest projected edge there. Sets *cut for kPartToClip.
Sight ClassifyFace(const Scene& scene,
                   const std::vector<ViewGeometry>& views,
                   uint32_t f,
                   const ViewSelectionOptions& options,
                   Cut* cut,
                   ViewStats* stats) {
  const double cos_max = std::cos(options.max_view_angle_deg * std::numbers::pi / 180.0);
  // Cut points lie half a pixel inside the candidates' border, so that the
  // inner piece projects inside it despite rounding.
  const double margin = options.border_px + 0.5;
  // With cuts, a sample point in that outer strip does not count as seen:
  // no piece there can become a candidate, and the pieces outside a cut
  // (whose corners lie on it) would otherwise be split on at midpoints.
  const double part_margin = options.clip_at_photo_borders ? margin : 0.0;
  const mesh::Mesh& m = scene.mesh();
  const Vec3f n = scene.FaceNormal(f);
  Sight sight = Sight::kUnseen;
  int clip_view = -1;
  int clip_inside = 0;
  bool clip_in[3] = {false, false, false};
  for (size_t v = 0; v < views.size(); ++v) {
    const ViewGeometry& view = views[v];
    Eigen::Vector2d px[3];
    if (SeesWhole(scene, view, f, options, px, stats)) return Sight::kWhole;
    if (options.clip_at_photo_borders && n.squaredNorm() >= 0.5f) {
      bool in[3];
      int corners_in = 0;
      for (int k = 0; k < 3; ++k) {
        in[k] = InsideView(view, n, m.positions[m.faces[f][k]], cos_max, margin);
        corners_in += in[k];
      }
      if (corners_in == 1 || corners_in == 2) {
        // The photo that holds the most of the face: count the sample
        // points of SeenInPart inside it (no rays; occlusion is checked for
        // the chosen photo only).
        const Vec3f c0 = m.positions[m.faces[f][0]];
        const Vec3f c1 = m.positions[m.faces[f][1]];
        const Vec3f c2 = m.positions[m.faces[f][2]];
        const Vec3f centroid = (c0 + c1 + c2) / 3.0f;
        int inside = 0;
        for (int i = 0; i <= 3; ++i) {
          for (int j = 0; i + j <= 3; ++j) {
            Vec3f point = (1.0f - i / 3.0f - j / 3.0f) * c0 + (i / 3.0f) * c1 + (j / 3.0f) * c2;
            point += 0.05f * (centroid - point);
            inside += InsideView(view, n, point, cos_max, margin);
          }
        }
        if (inside > clip_inside) {
          clip_inside = inside;
          clip_view = static_cast<int>(v);
          std::copy(in, in + 3, clip_in);
        }
      }
    }
    if (sight == Sight::kPartToSplit) continue;  // still looking for a whole view
    const double size = SeenInPart(scene, view, f, cos_max, part_margin, stats);
    if (size >= options.min_split_px) {
      sight = Sight::kPartToSplit;
    } else if (size >= 0.0) {
      sight = Sight::kPartSmall;
    }
  }
  if (clip_view >= 0 && SeenInPart(scene, views[clip_view], f, cos_max, part_margin, stats) >= options.min_clip_px) {
    Cut c;
    if (BorderCut(m, n, views[clip_view], f, clip_in, cos_max, margin, &c)) {
      *cut = c;
      return Sight::kPartToClip;
    }
  }
  return sight;
}

uint64_t EdgeKey(uint32_t a, uint32_t b) {
  return (uint64_t{std::min(a, b)} << 32) | std::max(a, b);
}

// New vertex at (1 - t) a + t b on edge (a, b), every vertex attribute
// interpolated (t = 1/2 gives exactly the midpoint).
uint32_t AddEdgePoint(mesh::Mesh* m, uint32_t a, uint32_t b, float t) {
  const uint32_t v = static_cast<uint32_t>(m->positions.size());
  const float s = 1.0f - t;
  m->positions.push_back(s * m->positions[a] + t * m->positions[b]);
  if (!m->normals.empty()) {
    const Vec3f n = s * m->normals[a] + t * m->normals[b];
    m->normals.push_back(n.squaredNorm() > 0 ? Vec3f(n.normalized()) : m->normals[a]);
  }
  if (!m->colors.empty()) {
    mesh::Rgb8 c;
    for (int k = 0; k < 3; ++k) {
      c[k] = static_cast<uint8_t>(std::lround(s * float(m->colors[a][k]) + t * float(m->colors[b][k])));
    }
    m->colors.push_back(c);
  }
  for (mesh::NamedScalar& sc : m->vertex_scalars) sc.values.push_back(s * sc.values[a] + t * sc.values[b]);
  return v;
}

// One round of conforming splits: every edge of a face marked kPartToSplit
// is split at its midpoint, the cut edges of a face marked kPartToClip at
// its cut points (an edge two faces would split takes a cut point before a
// midpoint, then the point of the first face in index order, so a midpoint
// split beside a cut does not move the cut off the border); each face is
// re-triangulated by the edges of it that are split. Returns the faces that
// changed (the pieces, old indices and appended).
std::vector<uint32_t> SplitFaces(const std::vector<Sight>& marked, const std::vector<Cut>& cuts, RefinedMesh* r) {
  mesh::Mesh& m = r->mesh;
  std::unordered_map<uint64_t, uint32_t> midpoint;
  const uint32_t nf = static_cast<uint32_t>(m.NumFaces());
  for (const Sight pass : {Sight::kPartToClip, Sight::kPartToSplit}) {
    for (uint32_t f = 0; f < nf; ++f) {
      if (marked[f] != pass) continue;
      for (int k = 0; k < 3; ++k) {
        const float t = pass == Sight::kPartToSplit ? 0.5f : cuts[f].t[k];
        if (t < 0.0f) continue;
        const uint32_t a = m.faces[f][k];
        const uint32_t b = m.faces[f][(k + 1) % 3];
        const auto [it, inserted] = midpoint.try_emplace(EdgeKey(a, b), 0u);
        if (inserted) it->second = AddEdgePoint(&m, a, b, t);
      }
    }
  }
  std::vector<uint32_t> changed;
  auto emit = [&](uint32_t parent, bool first, uint32_t a, uint32_t b, uint32_t c) {
    if (first) {
      m.faces[parent] = {a, b, c};
      changed.push_back(parent);
      return;
    }
    changed.push_back(static_cast<uint32_t>(m.faces.size()));
    m.faces.push_back({a, b, c});
    r->source_face.push_back(r->source_face[parent]);
    for (mesh::NamedScalar& s : m.face_scalars) s.values.push_back(s.values[parent]);
  };
  for (uint32_t f = 0; f < nf; ++f) {
    const mesh::Face face = m.faces[f];
    int64_t mid[3];
    int count = 0;
    for (int k = 0; k < 3; ++k) {
      const auto it = midpoint.find(EdgeKey(face[k], face[(k + 1) % 3]));
      mid[k] = it == midpoint.end() ? int64_t{-1} : int64_t{it->second};
      count += mid[k] >= 0;
    }
    if (count == 0) continue;
    // Corner i, the midpoint of edge (i, i+1), both counter-clockwise.
    auto c = [&](int i) { return face[i % 3]; };
    auto e = [&](int i) { return static_cast<uint32_t>(mid[i % 3]); };
    if (count == 3) {
      emit(f, true, c(0), e(0), e(2));
      emit(f, false, e(0), c(1), e(1));
      emit(f, false, e(2), e(1), c(2));
      emit(f, false, e(0), e(1), e(2));
    } else if (count == 1) {
      const int k = mid[0] >= 0 ? 0 : (mid[1] >= 0 ? 1 : 2);
      emit(f, true, c(k), e(k), c(k + 2));
      emit(f, false, e(k), c(k + 1), c(k + 2));
    } else {
      const int u = mid[0] < 0 ? 0 : (mid[1] < 0 ? 1 : 2);  // the edge not split
      const int k = u + 1;                                  // edges k and k+1 are split
      emit(f, true, e(k), c(k + 1), e(k + 1));
      emit(f, false, c(k), e(k), e(k + 1));
      emit(f, false, c(k), e(k + 1), c(k + 2));
    }
  }
  return changed;
}

}  // namespace

RefinedMesh RefineForViews(const mesh::Mesh& mesh,
                           const std::vector<TextureView>& views,
                           const ViewSelectionOptions& options,
                           ViewSelectionReport* report,
                           const std::string& source) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  for (const TextureView& view : views) view.camera.Check(view.name);
  std::vector<ViewGeometry> geometry;
  geometry.reserve(views.size());
  for (const TextureView& view : views) geometry.emplace_back(view);
  RefinedMesh r;
  r.mesh = mesh;
  r.mesh.wedge_uvs.clear();
  r.mesh.face_texture.clear();
  r.mesh.textures.clear();
  r.source_face.resize(mesh.NumFaces());
  std::iota(r.source_face.begin(), r.source_face.end(), 0u);
  std::vector<Sight> sight(mesh.NumFaces(), Sight::kUnseen);
  std::vector<Cut> cuts(mesh.NumFaces());
  std::vector<uint32_t> dirty(mesh.NumFaces());
  std::iota(dirty.begin(), dirty.end(), 0u);
  SceneOptions scene_options;
  scene_options.num_threads = options.num_threads;
  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  uint64_t levels = 0;
  uint64_t clipped = 0;
  for (int level = 0;; ++level) {
    sight.resize(r.mesh.NumFaces(), Sight::kUnseen);
    cuts.resize(r.mesh.NumFaces());
    {
      const Scene scene(r.mesh, scene_options, source);
      arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<size_t>(0, dirty.size(), 64), [&](const tbb::blocked_range<size_t>& range) {
              ViewStats stats;
              for (size_t i = range.begin(); i < range.end(); ++i) {
                sight[dirty[i]] = ClassifyFace(scene, geometry, dirty[i], options, &cuts[dirty[i]], &stats);
              }
            });
      });
    }
    if (level >= options.max_split_levels) break;
    std::vector<Sight> marked(r.mesh.NumFaces(), Sight::kUnseen);
    bool any = false;
    for (uint32_t f : dirty) {
      if (sight[f] == Sight::kPartToSplit || sight[f] == Sight::kPartToClip) {
        marked[f] = sight[f];
        any = true;
        clipped += sight[f] == Sight::kPartToClip;
      }
    }
    if (!any) break;
    dirty = SplitFaces(marked, cuts, &r);
    std::sort(dirty.begin(), dirty.end());
    ++levels;
  }
  if (report != nullptr) {
    report->input_faces = mesh.NumFaces();
    report->split_levels = levels;
    report->clipped_faces = clipped;
    report->refined_faces = r.mesh.NumFaces();
    report->seen_faces = report->seen_whole_faces = 0;
    report->seen_area = report->seen_whole_area = 0.0;
    for (uint32_t f = 0; f < r.mesh.NumFaces(); ++f) {
      if (sight[f] == Sight::kUnseen) continue;
      const mesh::Face& face = r.mesh.faces[f];
      const Vec3f& p0 = r.mesh.positions[face[0]];
      const double area = 0.5 * (r.mesh.positions[face[1]] - p0).cross(r.mesh.positions[face[2]] - p0).norm();
      ++report->seen_faces;
      report->seen_area += area;
      if (sight[f] == Sight::kWhole) {
        ++report->seen_whole_faces;
        report->seen_whole_area += area;
      }
    }
    report->refine_seconds = SecondsSince(start);
  }
  return r;
}

}  // namespace meshloc::render
