#include "libloc/feature_io.h"

#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <optional>
#include <set>
#include <unordered_set>

#include "libmesh/atomic_file.h"
#include "libmesh/error.h"

namespace meshloc::loc {
namespace {

// Debian's libhdf5 is built without --enable-threadsafe: every HDF5 call of
// the process must be serialized, whichever file it touches.
std::mutex& HdfMutex() {
  static std::mutex mutex;
  return mutex;
}

// Silences HDF5's own error stack printing (we report errors ourselves) once,
// under the mutex.
void InitHdf5Locked() {
  static const bool initialized = [] {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    return true;
  }();
  (void)initialized;
}

// An HDF5 identifier closed with `Close` when it goes out of scope.
template <herr_t (*Close)(hid_t)>
class Handle {
 public:
  Handle() = default;
  explicit Handle(hid_t id) : id_(id) {}
  ~Handle() { Reset(); }
  Handle(Handle&& other) noexcept : id_(other.id_) { other.id_ = -1; }
  Handle& operator=(Handle&& other) noexcept {
    if (this != &other) {
      Reset();
      id_ = other.id_;
      other.id_ = -1;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;

  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void Reset() {
    if (id_ >= 0) Close(id_);
    id_ = -1;
  }

 private:
  hid_t id_ = -1;
};

using FileHandle = Handle<H5Fclose>;
using GroupHandle = Handle<H5Gclose>;
using DatasetHandle = Handle<H5Dclose>;
using SpaceHandle = Handle<H5Sclose>;
using TypeHandle = Handle<H5Tclose>;
using PlistHandle = Handle<H5Pclose>;
using ObjectHandle = Handle<H5Oclose>;

std::string Quote(const std::string& name) {
  return "'" + name + "'";
}

std::vector<std::string> SplitPath(const std::string& name) {
  std::vector<std::string> parts;
  size_t start = 0;
  while (true) {
    const size_t end = name.find('/', start);
    parts.push_back(name.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return parts;
}

// True when `name` is a usable HDF5 path relative to the root: non-empty
// components ("a//b", "/a", "a/" are not names h5py would create for an
// image), none of them "." (HDF5 reads it as the current group).
bool IsValidObjectName(const std::string& name) {
  if (name.empty()) return false;
  for (const std::string& part : SplitPath(name)) {
    if (part.empty() || part == ".") return false;
  }
  return true;
}

// Whether the link chain `name` exists below `location`, component by
// component (H5Lexists fails, rather than answering false, when an
// intermediate group is missing).
bool LinkExistsLocked(hid_t location, const std::string& name) {
  if (!IsValidObjectName(name)) return false;
  std::string prefix;
  for (const std::string& part : SplitPath(name)) {
    prefix += prefix.empty() ? part : "/" + part;
    if (H5Lexists(location, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
  }
  return true;
}

H5I_type_t ObjectTypeLocked(hid_t location, const std::string& name) {
  if (!LinkExistsLocked(location, name)) return H5I_BADID;
  const ObjectHandle object(H5Oopen(location, name.c_str(), H5P_DEFAULT));
  if (!object.valid()) return H5I_BADID;
  return H5Iget_type(object.get());
}

FileHandle OpenFileLocked(const std::string& path, const char* what) {
  InitHdf5Locked();
  const ErrorLocation where{path};
  std::error_code ec;
  ThrowUnless(std::filesystem::is_regular_file(path, ec), where, std::string(what) + " file does not exist");
  ThrowUnless(H5Fis_hdf5(path.c_str()) > 0, where, "not an HDF5 file");
  FileHandle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT));
  ThrowUnless(file.valid(), where, "cannot open the HDF5 file");
  return file;
}

// The shape of a dataset.
std::vector<hsize_t> DatasetShape(hid_t dataset) {
  const SpaceHandle space(H5Dget_space(dataset));
  const int ndims = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
  if (ndims < 0) return {};
  std::vector<hsize_t> dims(ndims);
  H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  return dims;
}

std::string ShapeString(const std::vector<hsize_t>& dims) {
  if (dims.empty()) return "a scalar";
  std::string text;
  for (size_t i = 0; i < dims.size(); ++i) text += (i ? " x " : "") + std::to_string(dims[i]);
  return text;
}

// Reads a whole numeric dataset converted to `memory_type` (HDF5 converts
// float16, uint8, int16, ... on the fly). `T` must match `memory_type`.
template <typename T>
std::vector<T> ReadAllLocked(hid_t dataset, hid_t memory_type, size_t count, const ErrorLocation& where) {
  const TypeHandle file_type(H5Dget_type(dataset));
  const H5T_class_t type_class = H5Tget_class(file_type.get());
  ThrowUnless(type_class == H5T_FLOAT || type_class == H5T_INTEGER,
              where,
              "unsupported data type (not an integer or floating-point number)");
  std::vector<T> values(count);
  if (count > 0) {
    ThrowUnless(H5Dread(dataset, memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) >= 0,
                where,
                "cannot read the dataset");
  }
  return values;
}

struct OpenDataset {
  DatasetHandle dataset;
  std::vector<hsize_t> shape;
};

std::optional<OpenDataset> OpenOptionalDatasetLocked(hid_t group, const std::string& name, const ErrorLocation& where) {
  if (H5Lexists(group, name.c_str(), H5P_DEFAULT) <= 0) return std::nullopt;
  OpenDataset result{DatasetHandle(H5Dopen2(group, name.c_str(), H5P_DEFAULT)), {}};
  ThrowUnless(result.dataset.valid(), where, Quote(name) + " is not a dataset");
  result.shape = DatasetShape(result.dataset.get());
  return result;
}

OpenDataset OpenDatasetLocked(hid_t group, const std::string& name, const ErrorLocation& where) {
  std::optional<OpenDataset> dataset = OpenOptionalDatasetLocked(group, name, where);
  ThrowUnless(dataset.has_value(), where, "no " + Quote(name) + " dataset");
  return std::move(*dataset);
}

// The file type of IEEE binary16, as h5py stores numpy's float16 (HDF5 1.10
// has no predefined half type): sign bit 15, exponent bits 10..14, mantissa
// bits 0..9, bias 15, 2 bytes.
TypeHandle MakeFloat16Type() {
  TypeHandle type(H5Tcopy(H5T_IEEE_F32LE));
  H5Tset_fields(type.get(), 15, 10, 5, 0, 10);
  H5Tset_size(type.get(), 2);
  H5Tset_ebias(type.get(), 15);
  return type;
}

// Writes a 1-D or 2-D dataset `name` into `group` from native memory.
void WriteDatasetLocked(hid_t group,
                        const std::string& name,
                        const std::vector<hsize_t>& dims,
                        hid_t file_type,
                        hid_t memory_type,
                        const void* data,
                        const ErrorLocation& where) {
  const SpaceHandle space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr));
  // No modification times in the file, so equal contents give equal bytes
  // (the pipeline compares its outputs across runs).
  const PlistHandle create_plist(H5Pcreate(H5P_DATASET_CREATE));
  H5Pset_obj_track_times(create_plist.get(), 0);
  const DatasetHandle dataset(
      H5Dcreate2(group, name.c_str(), file_type, space.get(), H5P_DEFAULT, create_plist.get(), H5P_DEFAULT));
  ThrowUnless(space.valid() && dataset.valid(), where, "cannot create dataset " + Quote(name));
  size_t count = 1;
  for (const hsize_t d : dims) count *= d;
  if (count > 0) {
    ThrowUnless(H5Dwrite(dataset.get(), memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) >= 0,
                where,
                "cannot write dataset " + Quote(name) + " (disk full?)");
  }
}

// Creates the group `name` below `file`, with intermediate groups for the
// components of a name with '/' (as h5py does).
GroupHandle CreateGroupLocked(hid_t file, const std::string& name, const ErrorLocation& where) {
  const PlistHandle link_plist(H5Pcreate(H5P_LINK_CREATE));
  H5Pset_create_intermediate_group(link_plist.get(), 1);
  const PlistHandle create_plist(H5Pcreate(H5P_GROUP_CREATE));
  H5Pset_obj_track_times(create_plist.get(), 0);
  GroupHandle group(H5Gcreate2(file, name.c_str(), link_plist.get(), create_plist.get(), H5P_DEFAULT));
  ThrowUnless(group.valid(), where, "cannot create the group");
  return group;
}

// A new HDF5 file at a temporary path next to `path`, committed by rename.
struct NewHdf5File {
  explicit NewHdf5File(const std::string& path) : output(path) {
    InitHdf5Locked();
    file = FileHandle(H5Fcreate(output.temp_path().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
    ThrowUnless(file.valid(),
                ErrorLocation{path},
                "cannot create the HDF5 file (temporary " + output.temp_path().string() + ")");
  }
  void CommitLocked() {
    const ErrorLocation where{output.destination().string()};
    ThrowUnless(H5Fflush(file.get(), H5F_SCOPE_GLOBAL) >= 0, where, "cannot flush the HDF5 file (disk full?)");
    const herr_t closed = H5Fclose(file.get());
    // Released either way: HDF5 invalidates the id even when closing fails.
    file = FileHandle();
    ThrowUnless(closed >= 0, where, "cannot close the HDF5 file (disk full?)");
    output.Commit();
  }

  AtomicOutputFile output;
  FileHandle file;
};

std::string ImageWhat(const std::string& image_name) {
  return "image " + Quote(image_name);
}

std::string PairWhat(const std::string& name0, const std::string& name1) {
  return "pair " + Quote(name0) + " " + Quote(name1);
}

std::string DashedName(const std::string& name) {
  std::string dashed = name;
  std::replace(dashed.begin(), dashed.end(), '/', '-');
  return dashed;
}

void CollectImageNamesLocked(hid_t group, const std::string& prefix, std::vector<std::string>* names) {
  H5G_info_t info;
  if (H5Gget_info(group, &info) < 0) return;
  for (hsize_t i = 0; i < info.nlinks; ++i) {
    const ssize_t length = H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
    if (length <= 0) continue;
    std::string child(static_cast<size_t>(length) + 1, '\0');
    H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, i, child.data(), child.size(), H5P_DEFAULT);
    child.resize(static_cast<size_t>(length));
    if (ObjectTypeLocked(group, child) != H5I_GROUP) continue;
    const GroupHandle sub(H5Gopen2(group, child.c_str(), H5P_DEFAULT));
    if (!sub.valid()) continue;
    std::string full = prefix;
    if (!full.empty()) full += '/';
    full += child;
    if (ObjectTypeLocked(sub.get(), "keypoints") == H5I_DATASET) names->push_back(full);
    CollectImageNamesLocked(sub.get(), full, names);
  }
}

}  // namespace

// ---------------------------------------------------------------------------
// FeatureFile

struct FeatureFile::Impl {
  FileHandle file;
};

FeatureFile::FeatureFile(const std::string& path) : path_(path), impl_(std::make_unique<Impl>()) {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  impl_->file = OpenFileLocked(path, "feature");
}

FeatureFile::~FeatureFile() {
  if (impl_) {
    const std::lock_guard<std::mutex> lock(HdfMutex());
    impl_.reset();
  }
}
FeatureFile::FeatureFile(FeatureFile&&) noexcept = default;
FeatureFile& FeatureFile::operator=(FeatureFile&& other) noexcept {
  if (this != &other) {
    const std::lock_guard<std::mutex> lock(HdfMutex());
    path_ = std::move(other.path_);
    impl_ = std::move(other.impl_);
  }
  return *this;
}

bool FeatureFile::Contains(const std::string& image_name) const {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  if (ObjectTypeLocked(impl_->file.get(), image_name) != H5I_GROUP) return false;
  const GroupHandle group(H5Gopen2(impl_->file.get(), image_name.c_str(), H5P_DEFAULT));
  return group.valid() && ObjectTypeLocked(group.get(), "keypoints") == H5I_DATASET;
}

namespace {

GroupHandle OpenImageGroupLocked(hid_t file, const std::string& image_name, const ErrorLocation& where) {
  ThrowUnless(ObjectTypeLocked(file, image_name) == H5I_GROUP, where, "no features for this image in the file");
  GroupHandle group(H5Gopen2(file, image_name.c_str(), H5P_DEFAULT));
  ThrowUnless(group.valid(), where, "cannot open the image's group");
  return group;
}

size_t KeypointCount(const OpenDataset& keypoints, const ErrorLocation& where) {
  ThrowUnless(keypoints.shape.size() == 2 && keypoints.shape[1] == 2,
              where,
              "'keypoints' has shape " + ShapeString(keypoints.shape) + ", expected N x 2");
  return static_cast<size_t>(keypoints.shape[0]);
}

}  // namespace

size_t FeatureFile::NumKeypoints(const std::string& image_name) const {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  const ErrorLocation where{path_, -1, ImageWhat(image_name)};
  const GroupHandle group = OpenImageGroupLocked(impl_->file.get(), image_name, where);
  return KeypointCount(OpenDatasetLocked(group.get(), "keypoints", where), where);
}

ImageFeatures FeatureFile::Read(const std::string& image_name, bool with_descriptors) const {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  const ErrorLocation where{path_, -1, ImageWhat(image_name)};
  const GroupHandle group = OpenImageGroupLocked(impl_->file.get(), image_name, where);
  ImageFeatures features;

  const OpenDataset keypoints = OpenDatasetLocked(group.get(), "keypoints", where);
  const size_t n = KeypointCount(keypoints, where);
  const std::vector<float> xy =
      ReadAllLocked<float>(keypoints.dataset.get(), H5T_NATIVE_FLOAT, 2 * n, {path_, -1, where.element + " keypoints"});
  features.keypoints.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const float x = xy[2 * i], y = xy[2 * i + 1];
    ThrowUnless(std::isfinite(x) && std::isfinite(y),
                {path_, -1, where.element + " keypoint " + std::to_string(i)},
                "non-finite keypoint coordinate");
    // hloc: (0, 0) at the centre of the top-left pixel; COLMAP: at its corner.
    features.keypoints[i] = Eigen::Vector2f(x + 0.5f, y + 0.5f);
  }

  if (const auto scores = OpenOptionalDatasetLocked(group.get(), "scores", where)) {
    ThrowUnless(
        scores->shape.size() == 1 && scores->shape[0] == n,
        where,
        "'scores' has shape " + ShapeString(scores->shape) + ", expected " + std::to_string(n) + " (one per keypoint)");
    features.scores =
        ReadAllLocked<float>(scores->dataset.get(), H5T_NATIVE_FLOAT, n, {path_, -1, where.element + " scores"});
  }

  if (const auto size = OpenOptionalDatasetLocked(group.get(), "image_size", where)) {
    ThrowUnless(size->shape.size() == 1 && size->shape[0] == 2,
                where,
                "'image_size' has shape " + ShapeString(size->shape) + ", expected 2 (width, height)");
    const std::vector<double> wh =
        ReadAllLocked<double>(size->dataset.get(), H5T_NATIVE_DOUBLE, 2, {path_, -1, where.element + " image_size"});
    for (const double v : wh) {
      ThrowUnless(std::isfinite(v) && v >= 0 && v <= 1e9 && v == std::round(v),
                  where,
                  "'image_size' is not a pair of non-negative integers");
    }
    features.image_width = static_cast<int>(wh[0]);
    features.image_height = static_cast<int>(wh[1]);
  }

  if (with_descriptors) {
    if (const auto descriptors = OpenOptionalDatasetLocked(group.get(), "descriptors", where)) {
      ThrowUnless(descriptors->shape.size() == 2 && descriptors->shape[1] == n && descriptors->shape[0] > 0,
                  where,
                  "'descriptors' has shape " + ShapeString(descriptors->shape) + ", expected D x " + std::to_string(n) +
                      " (hloc stores one column per keypoint)");
      const size_t d = static_cast<size_t>(descriptors->shape[0]);
      const std::vector<float> dn = ReadAllLocked<float>(
          descriptors->dataset.get(), H5T_NATIVE_FLOAT, d * n, {path_, -1, where.element + " descriptors"});
      features.descriptor_dim = static_cast<int>(d);
      features.descriptors.resize(n * d);
      for (size_t row = 0; row < d; ++row) {
        for (size_t i = 0; i < n; ++i) features.descriptors[i * d + row] = dn[row * n + i];
      }
    }
  }
  return features;
}

std::vector<std::string> FeatureFile::ImageNames() const {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  std::vector<std::string> names;
  const GroupHandle root(H5Gopen2(impl_->file.get(), "/", H5P_DEFAULT));
  if (root.valid()) CollectImageNamesLocked(root.get(), "", &names);
  std::sort(names.begin(), names.end());
  return names;
}

// ---------------------------------------------------------------------------
// FeatureFileWriter

struct FeatureFileWriter::Impl {
  Impl(const std::string& path, bool float16) : out(path), float16(float16) {}
  NewHdf5File out;
  bool float16;
  std::unordered_set<std::string> names;
  bool committed = false;
};

FeatureFileWriter::FeatureFileWriter(const std::string& path, bool float16) {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  impl_ = std::make_unique<Impl>(path, float16);
}

FeatureFileWriter::~FeatureFileWriter() {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  impl_.reset();
}

void FeatureFileWriter::Add(const std::string& image_name, const ImageFeatures& features) {
  const std::string path = impl_->out.output.destination().string();
  const ErrorLocation where{path, -1, ImageWhat(image_name)};
  ThrowUnless(!impl_->committed, where, "the feature file is already committed");
  ThrowUnless(IsValidObjectName(image_name), where, "not a valid image name (empty, or an empty path component)");
  const size_t n = features.NumKeypoints();
  const size_t d = static_cast<size_t>(std::max(features.descriptor_dim, 0));
  ThrowUnless(features.descriptor_dim >= 0 && features.descriptors.size() == n * d,
              where,
              "descriptors hold " + std::to_string(features.descriptors.size()) + " values, expected " +
                  std::to_string(n) + " x " + std::to_string(d));
  ThrowUnless(features.scores.empty() || features.scores.size() == n,
              where,
              "scores hold " + std::to_string(features.scores.size()) + " values, expected " + std::to_string(n));
  std::vector<float> xy(2 * n);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2f& p = features.keypoints[i];
    ThrowUnless(p.allFinite(), {path, -1, where.element + " keypoint " + std::to_string(i)}, "non-finite keypoint");
    // COLMAP (corner origin) to hloc (pixel-centre origin).
    xy[2 * i] = p.x() - 0.5f;
    xy[2 * i + 1] = p.y() - 0.5f;
  }
  std::vector<float> dn(n * d);
  for (size_t i = 0; i < n; ++i) {
    for (size_t row = 0; row < d; ++row) dn[row * n + i] = features.descriptors[i * d + row];
  }
  const std::vector<int64_t> size = {features.image_width, features.image_height};

  const std::lock_guard<std::mutex> lock(HdfMutex());
  ThrowUnless(impl_->names.insert(image_name).second, where, "the image is added twice");
  ThrowUnless(
      !LinkExistsLocked(impl_->out.file.get(), image_name), where, "the name collides with a group of another image");
  const TypeHandle half = MakeFloat16Type();
  const hid_t float_type = impl_->float16 ? half.get() : H5T_IEEE_F32LE;
  const GroupHandle group = CreateGroupLocked(impl_->out.file.get(), image_name, where);
  WriteDatasetLocked(group.get(), "keypoints", {n, 2}, float_type, H5T_NATIVE_FLOAT, xy.data(), where);
  if (d > 0) {
    WriteDatasetLocked(group.get(), "descriptors", {d, n}, float_type, H5T_NATIVE_FLOAT, dn.data(), where);
  }
  if (!features.scores.empty()) {
    WriteDatasetLocked(group.get(), "scores", {n}, float_type, H5T_NATIVE_FLOAT, features.scores.data(), where);
  }
  if (features.image_width > 0 && features.image_height > 0) {
    WriteDatasetLocked(group.get(), "image_size", {2}, H5T_STD_I64LE, H5T_NATIVE_INT64, size.data(), where);
  }
}

void FeatureFileWriter::Commit() {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  ThrowUnless(!impl_->committed, {impl_->out.output.destination().string()}, "the feature file is already committed");
  impl_->committed = true;
  impl_->out.CommitLocked();
}

void WriteFeatureFile(const std::vector<std::pair<std::string, ImageFeatures>>& features,
                      const std::string& path,
                      bool float16) {
  FeatureFileWriter writer(path, float16);
  for (const auto& [name, image_features] : features) writer.Add(name, image_features);
  writer.Commit();
}

// ---------------------------------------------------------------------------
// MatchFile

std::string PairKey(const std::string& name0, const std::string& name1) {
  return DashedName(name0) + "/" + DashedName(name1);
}

struct MatchFile::Impl {
  FileHandle file;
};

MatchFile::MatchFile(const std::string& path) : path_(path), impl_(std::make_unique<Impl>()) {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  impl_->file = OpenFileLocked(path, "match");
}

MatchFile::~MatchFile() {
  if (impl_) {
    const std::lock_guard<std::mutex> lock(HdfMutex());
    impl_.reset();
  }
}
MatchFile::MatchFile(MatchFile&&) noexcept = default;
MatchFile& MatchFile::operator=(MatchFile&& other) noexcept {
  if (this != &other) {
    const std::lock_guard<std::mutex> lock(HdfMutex());
    path_ = std::move(other.path_);
    impl_ = std::move(other.impl_);
  }
  return *this;
}

namespace {

struct PairLocation {
  std::string key;
  bool reversed = false;
};

// hloc's find_pair: the forward key, the reversed key, then the old flat
// "name0_name1" key either way.
std::optional<PairLocation> FindPairLocked(hid_t file, const std::string& name0, const std::string& name1) {
  const std::string dashed0 = DashedName(name0), dashed1 = DashedName(name1);
  const PairLocation candidates[] = {{dashed0 + "/" + dashed1, false},
                                     {dashed1 + "/" + dashed0, true},
                                     {dashed0 + "_" + dashed1, false},
                                     {dashed1 + "_" + dashed0, true}};
  for (const PairLocation& candidate : candidates) {
    if (ObjectTypeLocked(file, candidate.key) != H5I_GROUP) continue;
    const GroupHandle group(H5Gopen2(file, candidate.key.c_str(), H5P_DEFAULT));
    if (group.valid() && ObjectTypeLocked(group.get(), "matches0") == H5I_DATASET) return candidate;
  }
  return std::nullopt;
}

}  // namespace

bool MatchFile::Contains(const std::string& name0, const std::string& name1) const {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  return FindPairLocked(impl_->file.get(), name0, name1).has_value();
}

PairMatches MatchFile::Read(const std::string& name0,
                            const std::string& name1,
                            size_t num_keypoints0,
                            size_t num_keypoints1) const {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  const ErrorLocation where{path_, -1, PairWhat(name0, name1)};
  const std::optional<PairLocation> location = FindPairLocked(impl_->file.get(), name0, name1);
  ThrowUnless(location.has_value(),
              where,
              "no matches for this pair in the file (looked for " + Quote(PairKey(name0, name1)) + " and reversed)");
  const GroupHandle group(H5Gopen2(impl_->file.get(), location->key.c_str(), H5P_DEFAULT));
  // Stored as (first, second) = (name1, name0) when reversed.
  const size_t stored_n = location->reversed ? num_keypoints1 : num_keypoints0;
  const size_t other_n = location->reversed ? num_keypoints0 : num_keypoints1;
  const std::string stored_what = location->reversed ? "(stored reversed as " + Quote(location->key) + ") " : "";

  const OpenDataset matches = OpenDatasetLocked(group.get(), "matches0", where);
  ThrowUnless(matches.shape.size() == 1 && matches.shape[0] == stored_n,
              where,
              stored_what + "'matches0' has shape " + ShapeString(matches.shape) + ", expected " +
                  std::to_string(stored_n) + " (the keypoints of " + Quote(location->reversed ? name1 : name0) + ")");
  const std::vector<int64_t> stored = ReadAllLocked<int64_t>(
      matches.dataset.get(), H5T_NATIVE_INT64, stored_n, {path_, -1, where.element + " matches0"});
  std::vector<float> stored_scores;
  if (const auto scores = OpenOptionalDatasetLocked(group.get(), "matching_scores0", where)) {
    ThrowUnless(scores->shape.size() == 1 && scores->shape[0] == stored_n,
                where,
                stored_what + "'matching_scores0' has shape " + ShapeString(scores->shape) + ", expected " +
                    std::to_string(stored_n));
    stored_scores = ReadAllLocked<float>(
        scores->dataset.get(), H5T_NATIVE_FLOAT, stored_n, {path_, -1, where.element + " matching_scores0"});
  }
  for (size_t i = 0; i < stored_n; ++i) {
    const int64_t m = stored[i];
    ThrowUnless(m >= -1 && m < static_cast<int64_t>(other_n),
                {path_, -1, where.element + " matches0[" + std::to_string(i) + "]"},
                stored_what + "index " + std::to_string(m) + " is out of range (the other image has " +
                    std::to_string(other_n) + " keypoints)");
  }

  PairMatches result;
  if (!location->reversed) {
    result.matches0.assign(stored.begin(), stored.end());
    result.scores0 = std::move(stored_scores);
    return result;
  }
  // Inverting: keypoint j of name1 matched to i of name0 becomes matches0[i]
  // = j. Should several j claim the same i (a non-mutual matcher), the one
  // with the highest score wins, then the lowest j: deterministic.
  result.matches0.assign(num_keypoints0, -1);
  if (!stored_scores.empty()) result.scores0.assign(num_keypoints0, 0.0f);
  for (size_t j = 0; j < stored_n; ++j) {
    if (stored[j] < 0) continue;
    const size_t i = static_cast<size_t>(stored[j]);
    const bool better = result.matches0[i] < 0 || (!stored_scores.empty() && stored_scores[j] > result.scores0[i]);
    if (!better) continue;
    result.matches0[i] = static_cast<int32_t>(j);
    if (!stored_scores.empty()) result.scores0[i] = stored_scores[j];
  }
  return result;
}

// ---------------------------------------------------------------------------
// MatchFileWriter

struct MatchFileWriter::Impl {
  explicit Impl(const std::string& path) : out(path) {}
  NewHdf5File out;
  std::set<std::string> keys;
  bool committed = false;
};

MatchFileWriter::MatchFileWriter(const std::string& path) {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  impl_ = std::make_unique<Impl>(path);
}

MatchFileWriter::~MatchFileWriter() {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  impl_.reset();
}

void MatchFileWriter::Add(const std::string& name0, const std::string& name1, const PairMatches& matches) {
  const std::string path = impl_->out.output.destination().string();
  const ErrorLocation where{path, -1, PairWhat(name0, name1)};
  ThrowUnless(!impl_->committed, where, "the match file is already committed");
  ThrowUnless(!name0.empty() && !name1.empty() && DashedName(name0) != "." && DashedName(name1) != ".",
              where,
              "empty or invalid image name");
  ThrowUnless(matches.scores0.empty() || matches.scores0.size() == matches.matches0.size(),
              where,
              "scores0 holds " + std::to_string(matches.scores0.size()) + " values, matches0 " +
                  std::to_string(matches.matches0.size()));
  for (size_t i = 0; i < matches.matches0.size(); ++i) {
    ThrowUnless(matches.matches0[i] >= -1, where, "matches0[" + std::to_string(i) + "] is below -1");
  }
  const std::string key = PairKey(name0, name1);
  const std::lock_guard<std::mutex> lock(HdfMutex());
  ThrowUnless(impl_->keys.insert(key).second, where, "the pair is added twice (key " + Quote(key) + ")");
  const GroupHandle group = CreateGroupLocked(impl_->out.file.get(), key, where);
  const hsize_t n = matches.matches0.size();
  WriteDatasetLocked(group.get(), "matches0", {n}, H5T_STD_I32LE, H5T_NATIVE_INT32, matches.matches0.data(), where);
  if (!matches.scores0.empty()) {
    WriteDatasetLocked(
        group.get(), "matching_scores0", {n}, H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, matches.scores0.data(), where);
  }
}

void MatchFileWriter::Commit() {
  const std::lock_guard<std::mutex> lock(HdfMutex());
  ThrowUnless(!impl_->committed, {impl_->out.output.destination().string()}, "the match file is already committed");
  impl_->committed = true;
  impl_->out.CommitLocked();
}

void WriteMatchFile(const std::vector<std::tuple<std::string, std::string, PairMatches>>& matches,
                    const std::string& path) {
  MatchFileWriter writer(path);
  for (const auto& [name0, name1, pair_matches] : matches) writer.Add(name0, name1, pair_matches);
  writer.Commit();
}

}  // namespace meshloc::loc
