#include "canomap/trainer/train.hpp"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <functional>
#include <fstream>
#include <map>
#include <mutex>
#include <numeric>
#include <string_view>
#include <thread>

#include "canomap/core/error.hpp"
#include "canomap/core/files.hpp"
#include "canomap/core/json_fields.hpp"
#include "canomap/core/npy.hpp"
#include "canomap/core/progress.hpp"
#include "canomap/core/threads.hpp"
#include "canomap/trainer/model_file.hpp"
#include "dataset.hpp"
#include "model.hpp"
#include "plot.hpp"
#include "replicas.hpp"

namespace canomap {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace trainer;

namespace {

struct Batch {
  torch::Tensor images, segmentation, centre, size, size_weight;
  torch::Tensor instance, instance_weight;  // [B, h, w] centred-instance targets, [B] 1 for crop samples
  torch::Tensor point_batch, point_xy, point_vertex, point_object;
  int64_t step = 0;
};

Batch toDevice(Batch b, const torch::Device& device) {
  if (device.is_cpu()) return b;
  for (torch::Tensor* t : {&b.images, &b.segmentation, &b.centre, &b.size, &b.size_weight, &b.instance, &b.instance_weight, &b.point_batch, &b.point_xy, &b.point_vertex, &b.point_object})
    *t = t->to(device);
  return b;
}

Batch collate(const std::vector<Sample>& samples, int W, int H, int C) {
  const int64_t B = int64_t(samples.size()), w4 = W / kStride, h4 = H / kStride;
  Batch b;
  b.images = torch::empty({B, 3, H, W});
  b.segmentation = torch::empty({B, h4, w4}, torch::kLong);
  b.centre = torch::empty({B, C, h4, w4});
  b.size = torch::empty({B, 2, h4, w4});
  b.size_weight = torch::empty({B, h4, w4});
  b.instance = torch::zeros({B, h4, w4});
  b.instance_weight = torch::zeros({B});
  std::vector<int64_t> pb, pv, po;
  std::vector<float> pxy;
  for (int64_t i = 0; i < B; ++i) {
    const Sample& s = samples[size_t(i)];
    std::memcpy(b.images[i].data_ptr<float>(), s.image.data(), s.image.size() * sizeof(float));
    std::memcpy(b.segmentation[i].data_ptr<int64_t>(), s.segmentation.data(), s.segmentation.size() * sizeof(int64_t));
    std::memcpy(b.centre[i].data_ptr<float>(), s.centre.data(), s.centre.size() * sizeof(float));
    std::memcpy(b.size[i].data_ptr<float>(), s.size.data(), s.size.size() * sizeof(float));
    std::memcpy(b.size_weight[i].data_ptr<float>(), s.size_weight.data(), s.size_weight.size() * sizeof(float));
    if (!s.instance.empty()) {
      std::memcpy(b.instance[i].data_ptr<float>(), s.instance.data(), s.instance.size() * sizeof(float));
      b.instance_weight[i] = 1.f;
    }
    for (size_t k = 0; k < s.points.size(); ++k) {
      pb.push_back(i);
      pxy.push_back(s.points[k].x);
      pxy.push_back(s.points[k].y);
      pv.push_back(s.points[k].vertex);
      po.push_back(s.point_object[k]);
    }
  }
  const int64_t P = int64_t(pb.size());
  b.point_batch = torch::from_blob(pb.data(), {P}, torch::kLong).clone();
  b.point_xy = torch::from_blob(pxy.data(), {P, 2}, torch::kFloat).clone();
  b.point_vertex = torch::from_blob(pv.data(), {P}, torch::kLong).clone();
  b.point_object = torch::from_blob(po.data(), {P}, torch::kLong).clone();
  return b;
}

// Images [lo, hi) of a batch and their points (grouped by image, so a contiguous range).
Batch sliceBatch(const Batch& b, int64_t lo, int64_t hi) {
  Batch out;
  out.step = b.step;
  out.images = b.images.slice(0, lo, hi);
  out.segmentation = b.segmentation.slice(0, lo, hi);
  out.centre = b.centre.slice(0, lo, hi);
  out.size = b.size.slice(0, lo, hi);
  out.size_weight = b.size_weight.slice(0, lo, hi);
  out.instance = b.instance.slice(0, lo, hi);
  out.instance_weight = b.instance_weight.slice(0, lo, hi);
  const auto* image_of = b.point_batch.data_ptr<int64_t>();
  const int64_t P = b.point_batch.size(0);
  const int64_t first = std::lower_bound(image_of, image_of + P, lo) - image_of, last = std::lower_bound(image_of, image_of + P, hi) - image_of;
  out.point_batch = b.point_batch.slice(0, first, last) - lo;
  out.point_xy = b.point_xy.slice(0, first, last);
  out.point_vertex = b.point_vertex.slice(0, first, last);
  out.point_object = b.point_object.slice(0, first, last);
  return out;
}

// Batches for steps start, start + 1, ... made by background threads; batch k's images and
// augmentation depend only on (seed, k), so a resumed run sees exactly the same data.
class Loader {
 public:
  Loader(const TrainingSet& set, std::vector<size_t> indices, const AugmentOptions& aug, int batch, uint64_t seed, int64_t start, int threads, int prefetch)
      : set_(set), indices_(std::move(indices)), aug_(aug), batch_(batch), seed_(seed), next_(start), wanted_(start), prefetch_(prefetch) {
    for (int t = 0; t < std::max(1, threads); ++t) threads_.emplace_back([this] { run(); });
  }
  ~Loader() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    for (auto& t : threads_) t.join();
  }
  Batch get(int64_t step) {
    std::unique_lock<std::mutex> lock(mutex_);
    wanted_ = step;
    cv_.notify_all();
    cv_.wait(lock, [&] { return ready_.count(step) || !error_.empty(); });
    if (!error_.empty()) throw Error(error_);
    Batch b = std::move(ready_[step]);
    ready_.erase(step);
    cv_.notify_all();
    return b;
  }
  // The images of step `step`: an epoch is a seeded permutation of the training images.
  std::vector<size_t> imagesOf(int64_t step) const {
    const int64_t per_epoch = std::max<int64_t>(1, int64_t(indices_.size()) / batch_);
    const int64_t epoch = step / per_epoch, offset = (step % per_epoch) * batch_;
    std::vector<size_t> perm(indices_.size());
    std::iota(perm.begin(), perm.end(), size_t{0});
    std::mt19937_64 rng(mixSeed(seed_, uint64_t(epoch)));
    for (size_t i = perm.size(); i > 1; --i) std::swap(perm[i - 1], perm[size_t(rng() % i)]);
    std::vector<size_t> out;
    for (int k = 0; k < batch_; ++k) out.push_back(indices_[perm[size_t((offset + k) % int64_t(perm.size()))]]);
    return out;
  }

 private:
  void run() {
    for (;;) {
      int64_t step;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [&] { return stop_ || next_ < wanted_ + prefetch_; });
        if (stop_) return;
        step = next_++;
      }
      try {
        std::vector<Sample> samples;
        const auto images = imagesOf(step);
        for (size_t k = 0; k < images.size(); ++k)
          samples.push_back(makeSample(set_.images[images[k]], set_, aug_, mixSeed(mixSeed(seed_, uint64_t(step)), k)));
        Batch b = collate(samples, aug_.width, aug_.height, int(set_.objects.size()));
        b.step = step;
        std::lock_guard<std::mutex> lock(mutex_);
        ready_[step] = std::move(b);
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(mutex_);
        error_ = e.what();
      }
      cv_.notify_all();
    }
  }
  const TrainingSet& set_;
  std::vector<size_t> indices_;
  AugmentOptions aug_;
  int batch_;
  uint64_t seed_;
  int64_t next_, wanted_;
  int prefetch_;
  std::map<int64_t, Batch> ready_;
  std::string error_;
  bool stop_ = false;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<std::thread> threads_;
};

struct Losses {
  torch::Tensor total, embedding, segmentation, centre, size, instance;
};

// Geodesic distances [P, columns] (metres) from the ground-truth vertices to the vertices
// `columns` (all N when empty).
torch::Tensor geodesicRows(const ObjectData& obj, const torch::Tensor& vertices, const std::vector<int64_t>& columns) {
  const int64_t P = vertices.size(0), n = columns.empty() ? obj.vertices : int64_t(columns.size());
  auto rows = torch::empty({P, n});
  const auto* v = vertices.data_ptr<int64_t>();
  float* out = rows.data_ptr<float>();
  at::parallel_for(0, P, 16, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      if (columns.empty()) obj.geodesicRow(int32_t(v[i]), out + i * n);
      else obj.geodesicRow(int32_t(v[i]), columns.data(), n, out + i * n);
    }
  });
  return rows;
}

// The vertices the embedding loss of step `step` compares against: a seeded uniform sample of
// `count` of the object's N vertices (all when count is 0 or >= N). The softmax over a uniform
// sample of the surface is a Monte-Carlo estimate of the one over all vertices, at a fraction of
// the cost: with 25K vertices and ~2K points per batch, the full [P, N] logits are most of a step.
std::vector<int64_t> lossVertices(int64_t N, int count, uint64_t seed, int64_t step, size_t object) {
  if (count <= 0 || count >= N) return {};
  std::mt19937_64 rng(mixSeed(mixSeed(seed ^ 0x5eed, uint64_t(step)), object));
  std::vector<int64_t> all(static_cast<size_t>(N));
  std::iota(all.begin(), all.end(), int64_t{0});
  for (int k = 0; k < count; ++k) std::swap(all[size_t(k)], all[size_t(k) + size_t(rng() % uint64_t(N - k))]);
  all.resize(size_t(count));
  std::sort(all.begin(), all.end());
  return all;
}

Losses computeLosses(CseNet& net, const Batch& b, const TrainingSet& set, const std::vector<torch::Tensor>& phi, const TrainOptions& o) {
  torch::Tensor packed;
  {
    const CpuBf16Autocast bf16(o.precision == "bf16");
    packed = net->forward(b.images);
  }
  const auto out = net->split(packed.to(torch::kFloat));  // the losses in float32
  Losses l;
  l.segmentation = torch::nn::functional::cross_entropy(out.segmentation, b.segmentation,
                                                        torch::nn::functional::CrossEntropyFuncOptions().ignore_index(kIgnoreLabel));
  l.centre = centreFocalLoss(out.centre, b.centre);
  const auto w = b.size_weight.unsqueeze(1);
  l.size = (torch::abs(out.size - b.size) * w).sum() / w.sum().clamp_min(1.0);
  const torch::Device device = b.images.device();
  l.embedding = torch::zeros({}, device);
  l.instance = torch::zeros({}, device);
  if (out.instance.defined()) {
    // Per crop sample, the mean over its cells; whole-image samples have no centred instance.
    const auto per_cell = torch::nn::functional::binary_cross_entropy_with_logits(
        out.instance.squeeze(1), b.instance, torch::nn::functional::BinaryCrossEntropyWithLogitsFuncOptions().reduction(torch::kNone));
    const auto w_img = b.instance_weight;
    l.instance = (per_cell.mean({1, 2}) * w_img).sum() / w_img.sum().clamp_min(1.0);
  }
  if (b.point_xy.size(0) > 0) {
    const auto e_all = samplePoints(out.embedding, b.point_batch, b.point_xy, o.input_width, o.input_height);
    const auto e_unit = e_all / e_all.norm(2, 1, true).clamp_min(1e-6);
    int64_t counted = 0;
    torch::Tensor sum = torch::zeros({}, device);
    for (size_t obj = 0; obj < set.objects.size(); ++obj) {
      const auto idx = (b.point_object == int64_t(obj)).nonzero().view(-1);
      if (idx.numel() == 0) continue;
      const auto columns = lossVertices(set.objects[obj]->vertices, o.loss_vertices, o.seed, b.step, obj);
      auto E = net->vertexEmbeddings(int(obj), phi[obj], columns);
      const auto gt = b.point_vertex.index_select(0, idx);
      const double sigma_g = o.sigma_g_fraction * set.objects[obj]->diameter_m;
      const auto G = geodesicRows(*set.objects[obj], gt.cpu(), columns).to(device);
      sum = sum + softEmbeddingLoss(e_unit.index_select(0, idx), E, G, o.sigma_e, sigma_g) * double(idx.numel());
      counted += idx.numel();
    }
    l.embedding = sum / double(std::max<int64_t>(1, counted));
  }
  l.total = o.weight_embedding * l.embedding + o.weight_segmentation * l.segmentation + o.weight_centre * l.centre + o.weight_size * l.size +
            o.weight_instance * l.instance;
  return l;
}

struct ValidationResult {
  double mask_iou = 0, median = 0, mean = 0, under5 = 0, under10 = 0, gps = 0;
  double instance_iou = -1;  // the crops' own-instance masks (the instance head and the object's class) against the centred instance; -1: no head
  // Up to the mirror symmetry: the error to the nearer of the true vertex and its mirror image
  // (objects with a symmetry plane; -1 when none has one). A median far below `median` means
  // the errors are mostly left-right confusions.
  double median_mirror = -1;
  int64_t points = 0;
  std::vector<int32_t> correspondences;  // per scored point: object, true vertex, predicted vertex
};

// Canonical positions scaled to the object's box, as RGB: the colours of val_canonical_map.png.
std::vector<float> vertexColours(const ObjectData& obj) {
  const Eigen::Vector3d lo = obj.canonical.colwise().minCoeff(), hi = obj.canonical.colwise().maxCoeff();
  std::vector<float> rgb(size_t(obj.canonical.rows()) * 3);
  for (Eigen::Index i = 0; i < obj.canonical.rows(); ++i)
    for (int c = 0; c < 3; ++c) rgb[size_t(i) * 3 + c] = float((obj.canonical(i, c) - lo[c]) / std::max(1e-12, hi[c] - lo[c]));
  return rgb;
}

// `colours`: vertexColours of each object.
CanonicalMapRow overlayRow(const Sample& sample, const torch::Tensor& pred_class, const torch::Tensor& embedding, const std::vector<torch::Tensor>& E,
                           const std::vector<std::vector<float>>& colours, const TrainOptions& o) {
  CanonicalMapRow row;
  row.width = o.input_width, row.height = o.input_height;
  row.image = sample.image;
  const size_t plane = size_t(row.width) * size_t(row.height);
  for (int c = 0; c < 3; ++c)
    for (size_t i = 0; i < plane; ++i) row.image[size_t(c) * plane + i] = row.image[size_t(c) * plane + i] * kImageStd[c] + kImageMean[c];
  row.map_height = int(pred_class.size(0)), row.map_width = int(pred_class.size(1));
  row.predicted_rgb.assign(size_t(row.map_width) * size_t(row.map_height) * 3, -1.f);
  const auto cls = pred_class.contiguous();
  const auto e = embedding.permute({1, 2, 0}).reshape({-1, embedding.size(0)});
  const auto e_unit = e / e.norm(2, 1, true).clamp_min(1e-6);
  for (size_t obj = 0; obj < colours.size(); ++obj) {
    const auto cells = cls.view(-1).eq(int64_t(obj) + 1).nonzero().view(-1);
    if (cells.numel() == 0) continue;
    const auto vertex = torch::mm(e_unit.index_select(0, cells.to(e_unit.device())), E[obj].t()).argmax(1).cpu();
    for (int64_t i = 0; i < cells.numel(); ++i)
      for (int c = 0; c < 3; ++c) row.predicted_rgb[size_t(cells[i].item<int64_t>()) * 3 + c] = colours[obj][size_t(vertex[i].item<int64_t>()) * 3 + c];
  }
  for (size_t k = 0; k < sample.points.size(); ++k) {
    const std::vector<float>& c = colours[size_t(sample.point_object[k])];
    row.points.emplace_back(sample.points[k].x, sample.points[k].y);
    const size_t v = size_t(sample.points[k].vertex) * 3;
    row.point_rgb.push_back({c[v], c[v + 1], c[v + 2]});
  }
  return row;
}

// Scores the held-out images as inference reads them: whole images, or, for a model trained on
// crops, each instance's crop (at the crop range's middle; the box is the ground truth's, so
// detection is not scored). The first `overlays` views also go into `rows` for
// val_canonical_map.png.
ValidationResult validate(CseNet& net, const TrainingSet& set, const std::vector<size_t>& images, const std::vector<torch::Tensor>& phi,
                          const TrainOptions& o, const torch::Device& device, std::vector<CanonicalMapRow>* rows = nullptr, size_t overlays = 4) {
  torch::NoGradGuard no_grad;
  net->eval();
  AugmentOptions aug;
  aug.width = o.input_width, aug.height = o.input_height, aug.augment = false, aug.dense_points = 0;
  aug.crop_extent_min = o.crop_extent_min, aug.crop_extent_max = o.crop_extent_max;
  std::vector<torch::Tensor> E;
  for (size_t obj = 0; obj < set.objects.size(); ++obj) E.push_back(net->vertexEmbeddings(int(obj), phi[obj]));
  double inter = 0, uni = 0, instance_inter = 0, instance_uni = 0;
  ValidationResult r;
  std::vector<std::vector<float>> colours;  // vertex colours, made for the first overlay row
  std::vector<double> errors;  // geodesic error / diameter
  std::vector<double> mirror_errors;
  double gps = 0;
  std::vector<std::pair<size_t, int>> views;  // image, instance (-1: the whole image)
  for (size_t i : images) {
    if (o.crop_probability <= 0) {
      views.push_back({i, -1});
      continue;
    }
    const ImageRecord& record = set.images[i];
    for (size_t k = 0; k < record.instances.size(); ++k)
      if (croppable(record.instances[k])) views.push_back({i, int(k)});
  }
  for (size_t start = 0; start < views.size(); start += 8) {
    std::vector<Sample> samples;
    for (size_t k = start; k < std::min(views.size(), start + 8); ++k) {
      aug.crop_instance = views[k].second;
      samples.push_back(makeSample(set.images[views[k].first], set, aug, 0));
    }
    const Batch b = toDevice(collate(samples, o.input_width, o.input_height, int(set.objects.size())), device);
    const auto out = net->split(net->forward(b.images));
    const auto pred_class = out.segmentation.argmax(1);
    const auto scored = b.segmentation.ne(kIgnoreLabel);  // pixels of instances marked ignore are not scored
    const auto pred_fg = pred_class.ne(0) & scored, gt_fg = b.segmentation.gt(0);
    inter += (pred_fg & gt_fg).sum().item<double>();
    uni += (pred_fg | gt_fg).sum().item<double>();
    if (out.instance.defined()) {
      const auto has = b.instance_weight.gt(0).view({-1, 1, 1});
      const auto pred_own = pred_fg & out.instance.squeeze(1).gt(0) & has, gt_own = b.instance.gt(0.5) & has;
      instance_inter += (pred_own & gt_own).sum().item<double>();
      instance_uni += (pred_own | gt_own).sum().item<double>();
    }
    for (size_t k = 0; rows && start + k < overlays && k < samples.size(); ++k) {
      if (colours.empty())
        for (const auto& obj : set.objects) colours.push_back(vertexColours(*obj));
      rows->push_back(overlayRow(samples[k], pred_class[int64_t(k)].cpu(), out.embedding[int64_t(k)], E, colours, o));
    }
    if (b.point_xy.size(0) == 0) continue;
    const auto e = samplePoints(out.embedding, b.point_batch, b.point_xy, o.input_width, o.input_height);
    const auto e_unit = e / e.norm(2, 1, true).clamp_min(1e-6);
    for (size_t obj = 0; obj < set.objects.size(); ++obj) {
      const auto idx = (b.point_object == int64_t(obj)).nonzero().view(-1);
      if (idx.numel() == 0) continue;
      const auto pred = torch::mm(e_unit.index_select(0, idx), E[obj].t()).argmax(1).cpu();
      const auto gt = b.point_vertex.index_select(0, idx).cpu();
      const double d = set.objects[obj]->diameter_m, kappa = 0.15 * d;
      for (int64_t i = 0; i < idx.numel(); ++i) {
        const ObjectData& object = *set.objects[obj];
        const auto p = int32_t(pred[i].item<int64_t>()), v = int32_t(gt[i].item<int64_t>());
        const double g = object.geodesic(p, v);
        errors.push_back(g / d);
        r.correspondences.insert(r.correspondences.end(), {int32_t(obj), v, p});
        if (!object.flip_map.empty()) mirror_errors.push_back(std::min(g, double(object.geodesic(p, object.flip_map[size_t(v)]))) / d);
        gps += std::exp(-g * g / (2 * kappa * kappa));
      }
    }
  }
  net->train();
  r.mask_iou = uni > 0 ? inter / uni : 0;
  if (instance_uni > 0) r.instance_iou = instance_inter / instance_uni;
  r.points = int64_t(errors.size());
  if (!errors.empty()) {
    std::sort(errors.begin(), errors.end());
    r.median = errors[errors.size() / 2];
    r.mean = std::accumulate(errors.begin(), errors.end(), 0.0) / double(errors.size());
    r.under5 = double(std::lower_bound(errors.begin(), errors.end(), 0.05) - errors.begin()) / double(errors.size());
    r.under10 = double(std::lower_bound(errors.begin(), errors.end(), 0.10) - errors.begin()) / double(errors.size());
    r.gps = gps / double(errors.size());
  }
  if (!mirror_errors.empty()) {
    std::nth_element(mirror_errors.begin(), mirror_errors.begin() + long(mirror_errors.size() / 2), mirror_errors.end());
    r.median_mirror = mirror_errors[mirror_errors.size() / 2];
  }
  return r;
}

json configJson(const TrainOptions& o, const TrainingSet& set) {
  json objects = json::array();
  for (const auto& obj : set.objects)
    objects.push_back({{"name", obj->name}, {"bundle", obj->bundle.string()}, {"vertices", obj->vertices}, {"lbo", obj->K}, {"diameter_m", obj->diameter_m}});
  json datasets = json::array();
  for (const auto& d : o.datasets) datasets.push_back(fs::absolute(d).string());
  json config = {{"config", o.config}, {"input", {o.input_width, o.input_height}}, {"embedding_dim", o.embedding_dim}, {"batch", o.batch},
          {"seed", o.seed}, {"steps", o.steps}, {"lr", o.lr}, {"weight_decay", o.weight_decay}, {"warmup_steps", o.warmup_steps},
          {"grad_clip", o.grad_clip}, {"sigma_e", o.sigma_e}, {"sigma_g_fraction", o.sigma_g_fraction},
          {"weights", {{"embedding", o.weight_embedding}, {"segmentation", o.weight_segmentation}, {"centre", o.weight_centre}, {"size", o.weight_size}}},
          {"dense_points", o.dense_points}, {"loss_vertices", o.loss_vertices}, {"flip", o.flip_probability}, {"flip_max_residual", o.flip_max_residual},
          {"augment", {{"scale", {o.scale_min, o.scale_max}}, {"crop_probability", o.crop_probability}, {"crop_extent", {o.crop_extent_min, o.crop_extent_max}},
                       {"crop_jitter", o.crop_jitter}, {"camera", o.camera_augment}}},
          {"objects", objects}, {"datasets", datasets}};
  // Recorded only when on, so that runs started before the option existed still --resume.
  if (o.camera_augment && o.low_light_probability > 0) config["augment"]["low_light"] = o.low_light_probability;
  if (o.precision == "bf16") config["precision"] = "bf16";
  if (o.instance_mask && o.crop_probability > 0) {
    config["instance_mask"] = true;
    config["weights"]["instance"] = o.weight_instance;
  }
  return config;
}

// Linear warm-up, then cosine decay to 5% over the run's progress: the larger of the fraction of
// --steps done and, under --minutes, the fraction of the time budget spent, so that a run cut
// short by its budget has still annealed when it stops (the schedule then depends on the speed
// of the machine, as the step it stops at already did).
double learningRate(const TrainOptions& o, int64_t step, double time_fraction) {
  if (step < o.warmup_steps) return o.lr * double(step + 1) / double(o.warmup_steps);
  const double t = std::max(time_fraction, double(step - o.warmup_steps) / double(std::max<int64_t>(1, o.steps - o.warmup_steps)));
  return o.lr * (0.05 + 0.95 * 0.5 * (1 + std::cos(M_PI * std::min(1.0, t))));
}

void saveCheckpoint(const fs::path& run, CseNet& net, torch::optim::AdamW& opt, int64_t step, double train_seconds, double minutes) {
  torch::serialize::OutputArchive archive;
  net->save(archive);
  torch::serialize::OutputArchive opt_archive;
  opt.save(opt_archive);
  archive.write("optimizer", opt_archive);
  archive.write("step", torch::tensor(step));
  archive.write("train_seconds", torch::tensor(train_seconds, torch::kDouble));
  archive.write("minutes", torch::tensor(minutes, torch::kDouble));  // the time budget (0: none)
  const fs::path tmp = temporaryPathFor(run / "checkpoint.pt");
  archive.save_to(tmp.string());
  fs::rename(tmp, run / "checkpoint.pt");
}

// metrics.csv: a line per training step (the training columns) and one per validation (the
// validation columns), each padded with empty fields to the whole header.
constexpr std::string_view kTrainingColumns = "step,loss,loss_embedding,loss_segmentation,loss_centre,loss_size,loss_instance,lr,images_per_s";
constexpr std::string_view kValidationColumns = "val_mask_iou,val_median_ge,val_mean_ge,val_under_5,val_under_10,val_gps,val_median_ge_mirror,val_instance_iou";
std::string emptyFields(std::string_view columns) { return std::string(size_t(std::count(columns.begin(), columns.end(), ',')) + 1, ','); }

// A run interrupted between checkpoints logged steps that its resumption repeats: keep the
// lines up to the checkpoint's step, so that metrics.csv has each step once.
void dropMetricsAfter(const fs::path& file, int64_t step) {
  std::ifstream in(file);
  std::string line, kept;
  if (!std::getline(in, line)) return;
  kept = line + "\n";
  while (std::getline(in, line)) {
    long long at = 0;
    const auto parsed = std::from_chars(line.data(), line.data() + line.size(), at);
    if (parsed.ec == std::errc() && *parsed.ptr == ',' && at <= step) kept += line + "\n";  // (a torn last line is dropped too)
  }
  in.close();
  writeFileAtomic(file, kept);
}

void drawCurves(const fs::path& run) {
  std::ifstream in(run / "metrics.csv");
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  {
    std::stringstream ss(line);
    std::string f;
    while (std::getline(ss, f, ',')) header.push_back(f);
  }
  std::map<std::string, Curve> curves;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string f;
    std::vector<std::string> fields;
    while (std::getline(ss, f, ',')) fields.push_back(f);
    if (!line.empty() && line.back() == ',') fields.push_back("");  // getline drops a trailing empty field
    if (fields.size() != header.size()) continue;
    const double step = std::stod(fields[0]);
    for (size_t i = 1; i < fields.size(); ++i)
      if (!fields[i].empty()) {
        curves[header[i]].name = header[i];
        curves[header[i]].x.push_back(step);
        curves[header[i]].y.push_back(std::stod(fields[i]));
      }
  }
  auto pick = [&](std::initializer_list<const char*> names) {
    std::vector<Curve> v;
    for (const char* n : names)
      if (curves.count(n)) v.push_back(curves[n]);
    return v;
  };
  plotCurves(run / "curves.png", {{"training losses", pick({"loss", "loss_embedding", "loss_segmentation", "loss_centre", "loss_size", "loss_instance"})},
                                  {"validation: geodesic error / diameter, and fractions under 5% and 10% of it", pick({"val_median_ge", "val_mean_ge", "val_median_ge_mirror", "val_under_5", "val_under_10"})},
                                  {"validation: mask IoU and GPS (kappa = 0.15 diameter)", pick({"val_mask_iou", "val_instance_iou", "val_gps"})}});
}

}  // namespace

TrainReport trainModel(const TrainOptions& options) {
  TrainOptions o = options;
  if (o.datasets.empty()) throw Error("train needs at least one dataset");
  if (o.input_width % 8 || o.input_height % 8 || o.input_width < 32 || o.input_height < 32)
    throw Error("--input must be at least 32 and a multiple of 8 in both sides (got " + std::to_string(o.input_width) + "x" + std::to_string(o.input_height) + ")");
  const int threads = o.threads > 0 ? o.threads : defaultThreadCount();
  torch::set_num_threads(threads);  // libtorch defaults to one thread here
  // A GPU when libtorch was built with CUDA and sees one (Debian's libtorch is CPU-only).
  const torch::Device device = torch::cuda::is_available() ? torch::Device(torch::kCUDA) : torch::Device(torch::kCPU);
  int replicas = o.replicas > 0 ? o.replicas : (o.batch % threads == 0 ? threads : 1);
  if (!device.is_cpu()) replicas = 1;
  const fs::path config_file = o.run_dir / "config.json";
  const bool resuming = o.resume && fs::exists(o.run_dir / "checkpoint.pt");
  const json started_config = resuming ? readJsonFile(config_file) : json();  // what a resume must match
  if (o.precision == "auto") {
    // A resumed run keeps the arithmetic it started with (its config.json says bf16, or nothing).
    const auto recorded = started_config.find("precision");
    if (!resuming) o.precision = device.is_cpu() && cpuHasNativeBf16() ? "bf16" : "fp32";
    else if (recorded == started_config.end()) o.precision = "fp32";
    else if (!recorded->is_string()) throw InputError(config_file, "precision", "must be a string");
    else o.precision = recorded->get<std::string>();
  }
  if (o.precision != "fp32" && o.precision != "bf16") throw Error("--precision must be auto, fp32 or bf16 (got '" + o.precision + "')");
  if (o.precision == "bf16" && !device.is_cpu()) throw Error("--precision bf16 is the CPU's autocast; on " + device.str() + " use fp32");
  if (replicas < 1 || replicas > o.batch || o.batch % replicas)
    throw Error("--replicas " + std::to_string(replicas) + " must divide the batch (" + std::to_string(o.batch) + ")");
  keepLargeAllocations();
  torch::manual_seed(o.seed);

  CocoInput coco;
  coco.image_root = o.coco_image_root;
  coco.bundles = parseBundleLocations(o.coco_bundles);
  TrainingSet set = loadTrainingSet(o.datasets, {}, coco);
  for (const auto& obj : set.objects) {
    if (o.quiet || obj->flip_map.empty() || obj->flip_residual <= o.flip_max_residual || o.flip_probability == 0) continue;
    std::fprintf(stderr, "train: no flips for %s: its mirror's mean residual is %.1f%% of the diameter (over --flip-max-residual %.1f%%)\n",
                 obj->name.c_str(), 100 * obj->flip_residual, 100 * o.flip_max_residual);
  }
  std::vector<size_t> train_images, val_images;
  TrainingSet val_set;
  const TrainingSet* val = &set;
  for (size_t i = 0; i < set.images.size(); ++i)
    if (!set.images[i].instances.empty()) train_images.push_back(i);
  if (!o.val_datasets.empty()) {
    val_set = loadTrainingSet(o.val_datasets, set.objects, coco);
    if (val_set.objects.size() != set.objects.size()) throw Error("the validation data hold objects the training data do not");
    for (size_t i = 0; i < val_set.images.size(); ++i)
      if (!val_set.images[i].instances.empty()) val_images.push_back(i);
    val = &val_set;
  } else {
    const size_t n_val = std::min(train_images.size() / 2, size_t(std::ceil(double(train_images.size()) * o.val_fraction)));
    val_images.assign(train_images.end() - long(n_val), train_images.end());
    train_images.resize(train_images.size() - n_val);
  }
  if (train_images.empty()) throw Error("no training image with an annotated instance in " + o.datasets[0].string());
  if (val_images.size() > size_t(o.val_images)) val_images.resize(size_t(o.val_images));

  fs::create_directories(o.run_dir);
  const json config = configJson(o, set);
  int64_t start_step = 0;
  double prior_seconds = 0;  // training time of the calls before a --resume (the --minutes budget spans them)
  // The time budget: --minutes, or on a --resume without it the budget the run was started with
  // (else its learning rate would jump back to the schedule by steps).
  double minutes = o.minutes;
  const ModelConfig mc = modelConfigFromJson(config);  // as export reads it
  CseNet net(mc);
  net->to(device);
  if (!o.init_weights.empty()) {
    torch::serialize::InputArchive archive;
    archive.load_from(o.init_weights.string(), device);
    net->backbone().load(archive);
  }
  torch::optim::AdamW opt(net->parameters(), torch::optim::AdamWOptions(o.lr).weight_decay(o.weight_decay));
  if (fs::exists(o.run_dir / "checkpoint.pt")) {
    if (!o.resume) throw Error(o.run_dir.string() + " holds a training run: pass --resume to continue it, or choose a new folder");
    if (started_config != config) throw InputError(config_file, "", "the run was started with other settings or data; use a new folder");
    torch::serialize::InputArchive archive;
    archive.load_from((o.run_dir / "checkpoint.pt").string(), device);
    net->load(archive);
    torch::serialize::InputArchive opt_archive;
    archive.read("optimizer", opt_archive);
    opt.load(opt_archive);
    torch::Tensor step;
    archive.read("step", step);
    start_step = step.item<int64_t>();
    torch::Tensor seconds;
    if (archive.try_read("train_seconds", seconds)) prior_seconds = seconds.item<double>();
    torch::Tensor budget;
    if (minutes <= 0 && archive.try_read("minutes", budget)) minutes = budget.item<double>();
    dropMetricsAfter(o.run_dir / "metrics.csv", start_step);
  } else {
    writeFileAtomic(config_file, config.dump(2) + "\n");
    std::ofstream(o.run_dir / "metrics.csv") << kTrainingColumns << "," << kValidationColumns << "\n";
  }
  std::vector<torch::Tensor> phi;
  for (const auto& obj : set.objects) phi.push_back(torch::from_blob(obj->phi.data(), {obj->vertices, obj->K}, torch::kFloat).to(device, false, true));
  std::vector<torch::Tensor> val_phi = phi;

  AugmentOptions aug;
  aug.width = o.input_width, aug.height = o.input_height;
  aug.flip_probability = o.flip_probability, aug.flip_max_residual = o.flip_max_residual, aug.scale_min = o.scale_min, aug.scale_max = o.scale_max;
  aug.color_jitter = o.color_jitter, aug.blur_probability = o.blur_probability, aug.noise_sigma = o.noise_sigma, aug.dense_points = o.dense_points;
  aug.crop_probability = o.crop_probability, aug.crop_extent_min = o.crop_extent_min, aug.crop_extent_max = o.crop_extent_max, aug.crop_jitter = o.crop_jitter;
  aug.low_light_probability = o.low_light_probability;
  if (!o.camera_augment) aug.low_light_probability = 0, aug.exposure_probability = 0, aug.gamma_min = aug.gamma_max = 1, aug.white_balance = 0, aug.jpeg_probability = 0;
  Loader loader(set, train_images, aug, o.batch, o.seed, start_step, o.loader_threads, 2);

  // Replica 0 is `net`; with more than one, every operation of a replica runs on one thread
  // (replicas.hpp).
  trainer::ReplicaSet replica_set(net, mc, replicas, device);
  const ScopedBlasThreads blas_threads(replicas > 1 ? 1 : threads);
  if (replicas > 1) at::set_num_threads(1);

  if (!o.quiet)
    std::fprintf(stderr, "train: %zu training / %zu validation images, %zu object%s, %s model, %dx%d input, batch %d, %d threads%s, on %s (%s), steps %lld..%lld\n",
                 train_images.size(), val_images.size(), set.objects.size(), set.objects.size() == 1 ? "" : "s", o.config.c_str(), o.input_width,
                 o.input_height, o.batch, threads, replicas > 1 ? (" (" + std::to_string(replicas) + " model replicas)").c_str() : "", device.str().c_str(),
                 o.precision == "bf16" ? "bfloat16 forward" : "float32",
                 (long long)start_step, (long long)o.steps);
  TrainReport report;
  net->train();
  ProgressBar bar("train", o.steps - start_step, "steps", !o.quiet);
  if (minutes > 0) bar.setTimeBudget(std::max(0.0, 60 * minutes - prior_seconds));
  const auto t0 = std::chrono::steady_clock::now();
  double smoothed = -1, images = 0;
  double side_seconds = 0;  // validation and checkpoints: left out of images/s
  int64_t step = start_step;
  std::ofstream metrics(o.run_dir / "metrics.csv", std::ios::app);
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  auto outsideTraining = [&](auto&& work) {  // its time is left out of images/s
    const double start = elapsed();
    work();
    side_seconds += elapsed() - start;
  };
  const std::string training_padding = emptyFields(kValidationColumns);
  auto timeFraction = [&] { return minutes > 0 ? (prior_seconds + elapsed()) / (60 * minutes) : 0.0; };
  int64_t validated_at = -1;
  auto runValidation = [&](int64_t at_step) {
    std::vector<CanonicalMapRow> overlay_rows;
    at::set_num_threads(threads);
    const ValidationResult v = validate(net, *val, val_images, val_phi, o, device, &overlay_rows);
    if (replicas > 1) at::set_num_threads(1);
    plotCanonicalMaps(o.run_dir / "val_canonical_map.png", overlay_rows);
    // The last validation's point pairs, so that the metrics can be recomputed from geodesics.npy.
    writeNpy(o.run_dir / "val_correspondences.npy", DType::Int32, {int64_t(v.correspondences.size() / 3), 3}, v.correspondences.data());
    metrics << at_step << emptyFields(kTrainingColumns) << v.mask_iou << "," << v.median << "," << v.mean << "," << v.under5 << "," << v.under10 << "," << v.gps << ",";
    if (v.median_mirror >= 0) metrics << v.median_mirror;
    metrics << ",";
    if (v.instance_iou >= 0) metrics << v.instance_iou;
    metrics << "\n";
    metrics.flush();
    report.val_mask_iou = v.mask_iou, report.val_median_geodesic_error = v.median, report.val_under_5 = v.under5, report.val_under_10 = v.under10, report.val_gps = v.gps;
    char mirror[48] = "";
    if (v.median_mirror >= 0) std::snprintf(mirror, sizeof mirror, "; median up to the mirror %.3f", v.median_mirror);
    char own[48] = "";
    if (v.instance_iou >= 0) std::snprintf(own, sizeof own, ", own-instance IoU %.3f", v.instance_iou);
    if (!o.quiet)
      std::fprintf(stderr, "\n  step %lld: loss %.4f, val mask IoU %.3f%s, geodesic error median %.3f (mean %.3f%s) of the diameter, %.1f%% under 5%%, %.1f%% under 10%%, GPS %.3f (%lld points)\n",
                   (long long)at_step, smoothed, v.mask_iou, own, v.median, v.mean, mirror, 100 * v.under5, 100 * v.under10, v.gps, (long long)v.points);
    drawCurves(o.run_dir);
    validated_at = at_step;
  };
  for (; step < o.steps; ++step) {
    if (interruptRequested() || timeFraction() >= 1 || (o.stop_after > 0 && step - start_step >= o.stop_after)) break;
    const auto t_wait = std::chrono::steady_clock::now();
    const Batch b = toDevice(loader.get(step), device);
    report.data_wait_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t_wait).count();
    const double lr = learningRate(o, step, timeFraction());
    for (auto& group : opt.param_groups()) static_cast<torch::optim::AdamWOptions&>(group.options()).lr(lr);
    opt.zero_grad();
    // Replica r takes images [r B / R, (r + 1) B / R); each backpropagates its losses / R, so
    // the summed gradient is the mean of the parts'.
    const int64_t part = b.images.size(0) / replicas;
    std::vector<Losses> parts(static_cast<size_t>(replicas));
    replica_set.step([&](CseNet& model, int r) {
      parts[size_t(r)] = computeLosses(model, sliceBatch(b, r * part, (r + 1) * part), set, phi, o);
      (parts[size_t(r)].total / double(replicas)).backward();
    });
    Losses l;
    for (torch::Tensor Losses::*term : {&Losses::total, &Losses::embedding, &Losses::segmentation, &Losses::centre, &Losses::size, &Losses::instance}) {
      torch::Tensor sum = parts[0].*term;
      for (int r = 1; r < replicas; ++r) sum = sum + parts[size_t(r)].*term;
      l.*term = sum.detach() / double(replicas);  // the mean of the parts' losses
    }
    torch::nn::utils::clip_grad_norm_(net->parameters(), o.grad_clip);
    opt.step();
    images += double(b.images.size(0));
    const double loss = l.total.item<double>();
    smoothed = smoothed < 0 ? loss : 0.95 * smoothed + 0.05 * loss;
    report.final_loss = loss;
    const double ips = images / std::max(1e-9, elapsed() - side_seconds);
    metrics << step + 1 << "," << loss << "," << l.embedding.item<double>() << "," << l.segmentation.item<double>() << "," << l.centre.item<double>()
            << "," << l.size.item<double>() << "," << l.instance.item<double>() << "," << lr << "," << ips << training_padding << "\n" << std::flush;  // readable while it runs (tail -f)
    bar.advance();
    const bool last = step + 1 == o.steps;
    if (((step + 1) % o.validate_every == 0 || last) && !val_images.empty()) outsideTraining([&] { runValidation(step + 1); });
    if ((step + 1) % o.checkpoint_every == 0 && !last)
      outsideTraining([&] { saveCheckpoint(o.run_dir, net, opt, step + 1, prior_seconds + elapsed(), minutes); });
  }
  bar.finish();
  // Stopped early (--minutes, --stop-after): the checkpoint's model is scored too.
  if (step > start_step && validated_at != step && !val_images.empty() && !interruptRequested()) outsideTraining([&] { runValidation(step); });
  metrics.flush();
  const double training_seconds = elapsed() - side_seconds;
  saveCheckpoint(o.run_dir, net, opt, step, prior_seconds + elapsed(), minutes);
  drawCurves(o.run_dir);
  report.steps_done = step;
  report.images_per_s = images / std::max(1e-9, training_seconds);
  if (interruptRequested()) throw Interrupted();
  return report;
}

void exportModel(const ExportOptions& e) {
  const fs::path config_file = e.run_dir / "config.json";
  const json config = readJsonFile(config_file);
  if (!fs::exists(e.run_dir / "checkpoint.pt")) throw InputError(e.run_dir / "checkpoint.pt", "", "missing: train first");
  std::vector<std::shared_ptr<ObjectData>> objects;
  const ModelConfig mc = modelConfigFromJson(config);
  for (const json& o : config.at("objects")) {
    objects.push_back(loadObjectData(o.at("bundle").get<std::string>()));
    if (objects.back()->vertices != o.at("vertices").get<int64_t>())
      throw InputError(o.at("bundle").get<std::string>(), "vertex_count", "the bundle changed since training");
    if (objects.back()->K != o.at("lbo").get<int>()) throw InputError(o.at("bundle").get<std::string>(), "lbo", "the bundle changed since training");
  }
  CseNet net(mc);
  torch::serialize::InputArchive archive;
  archive.load_from((e.run_dir / "checkpoint.pt").string(), torch::kCPU);  // also a checkpoint written on a GPU
  net->load(archive);
  net->eval();
  torch::NoGradGuard no_grad;
  torch::serialize::OutputArchive out;
  net->save(out);
  const std::string text = config.dump();
  out.write("canomap_config", torch::from_blob(const_cast<char*>(text.data()), {int64_t(text.size())}, torch::kUInt8).clone());
  for (size_t i = 0; i < objects.size(); ++i) {
    const ObjectData& o = *objects[i];
    const auto phi = torch::from_blob(const_cast<float*>(o.phi.data()), {o.vertices, o.K}, torch::kFloat);
    out.write("object" + std::to_string(i) + "/vertex_embeddings", net->vertexEmbeddings(int(i), phi).contiguous());
    auto verts = torch::empty({o.vertices, 3});
    for (int64_t r = 0; r < o.vertices; ++r)
      for (int c = 0; c < 3; ++c) verts[r][c] = float(o.canonical(r, c));
    out.write("object" + std::to_string(i) + "/vertices", verts);
    auto faces = torch::empty({o.faces.rows(), 3}, torch::kInt);
    std::memcpy(faces.data_ptr<int32_t>(), o.faces.data(), size_t(o.faces.size()) * sizeof(int32_t));
    out.write("object" + std::to_string(i) + "/faces", faces);
    if (!o.symmetry.empty()) out.write("object" + std::to_string(i) + "/symmetry", torch::from_blob(const_cast<int32_t*>(o.symmetry.data()), {o.vertices}, torch::kInt).clone());
  }
  const fs::path tmp = temporaryPathFor(e.output);
  out.save_to(tmp.string());
  fs::rename(tmp, e.output);
  if (!e.onnx.empty()) {
    const auto input = config.at("input");
    const fs::path tmp_onnx = temporaryPathFor(e.onnx);
    writeOnnx(net, input[0].get<int>(), input[1].get<int>(), tmp_onnx.string());
    // The same config and arrays as the .cmap: the ONNX file alone serves for inference.
    addModelDataToOnnx(tmp_onnx, readModelFile(e.output));
    fs::rename(tmp_onnx, e.onnx);
  }
}

}  // namespace canomap
