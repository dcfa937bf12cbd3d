// gmap-train: trains GMAP's networks on GMAP-layout datasets (gmap-data), in C++ on the CPU.
//   gmap-train seg  --data DIR [--data DIR2] --out RUN [--steps N --batch B --lr LR --seed S]
//   gmap-train para --data DIR --out RUN --init RUN/model.safetensors   (Para-Net only)
//   gmap-train afford --data DIR --init RUN/model.safetensors --out RUN2  (Afford-Net heads)
//   gmap-train eval --weights W --data DIR --split test --out REPORT     (Markdown + CSV)
//   gmap-train pretrain --shapes DIR [--shapes DIR2] --out RUN   (Point-MAE, unlabelled shapes)
//   gmap-train export --checkpoint RUN/checkpoint.safetensors --out W.safetensors [--dtype f16]
// Every run folder holds checkpoint.safetensors (resume with --resume), log.csv and, at the end,
// model.safetensors. See apps/gmap_train/README.md.
#include <CLI/CLI.hpp>
#include <cstdio>

#include "afford.hpp"
#include "evaluate.hpp"
#include "export.hpp"
#include "finetune.hpp"
#include "pretrain.hpp"

namespace {

void add_common(CLI::App* c, gmap_train::FinetuneOptions& o, std::string& config) {
  c->add_option("--data", o.data, "dataset folder(s) written by gmap-data")->required();
  c->add_option("--split", o.split, "split file to train on (train, val, test, all)");
  c->add_option("--categories", o.categories,
                "train only on these categories (comma separated, e.g. StorageFurniture)");
  c->add_option("--out", o.out, "run folder (checkpoint, log.csv, model.safetensors)")->required();
  c->add_option("--init", o.init, "weights to start from (pre-trained trunk or a seg run)");
  c->add_option("--config", config, "tiny, base, or a Config string (key=value;...)");
  c->add_option("--steps", o.steps, "optimizer steps");
  c->add_option("--warmup", o.warmup, "linear warm-up steps");
  c->add_option("--batch", o.batch, "samples per step (gradients accumulated)");
  c->add_option("--lr", o.lr, "peak learning rate (AdamW)");
  c->add_option("--min-lr", o.min_lr, "final learning rate of the cosine");
  c->add_option("--weight-decay", o.weight_decay, "AdamW decoupled weight decay");
  c->add_option("--clip", o.clip, "gradient norm clip");
  c->add_option("--seed", o.seed, "seed of the weights, data order and augmentation");
  c->add_option("--checkpoint-every", o.checkpoint_every, "steps between checkpoints");
  c->add_option("--stop-at", o.stop_at, "stop after this step (resumable); default: --steps");
  c->add_flag("--resume", o.resume, "continue from RUN/checkpoint.safetensors");
  c->add_flag(
      "--no-augment", [&](std::int64_t) { o.augment.enabled = false; }, "no augmentation");
  c->add_flag(
      "--quiet", [&](std::int64_t) { o.progress = false; }, "no progress line");
}

gmap::model::Config parse_config(const std::string& s) {
  if (s == "tiny") return gmap::model::Config::tiny();
  if (s == "base") return gmap::model::Config::base();
  return gmap::model::Config::parse(s);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "gmap-train: train GMAP's networks (Seg-Net, Para-Net, Afford-Net) on GMAP-layout datasets"};
  app.require_subcommand(1);
  gmap_train::FinetuneOptions seg, para;
  std::string seg_config = "tiny", para_config = "tiny";
  auto* s = app.add_subcommand("seg", "fine-tune the trunk with Seg-Net and Para-Net jointly");
  add_common(s, seg, seg_config);
  auto* p = app.add_subcommand("para", "fine-tune the trunk with Para-Net only");
  add_common(p, para, para_config);
  gmap_train::AffordOptions af;
  auto* a = app.add_subcommand("afford", "train Afford-Net's heads on a seg run's frozen trunk");
  a->add_option("--data", af.data, "dataset folder(s) written by gmap-data")->required();
  a->add_option("--split", af.split, "split file to train on (train, val, test, all)");
  a->add_option("--out", af.out, "run folder (checkpoint, log.csv, model.safetensors)")->required();
  a->add_option("--init", af.init, "weights of a seg run (RUN/model.safetensors)")->required();
  a->add_option("--steps", af.steps, "optimizer steps");
  a->add_option("--warmup", af.warmup, "linear warm-up steps");
  a->add_option("--batch", af.batch, "examples per step");
  a->add_option("--proposals", af.proposals, "rotation proposals per point (Min-of-N's n)");
  a->add_option("--contacts", af.sampling.contacts, "labelled contacts per example");
  a->add_option("--lr", af.lr, "peak learning rate (AdamW)");
  a->add_option("--min-lr", af.min_lr, "final learning rate of the cosine");
  a->add_option("--weight-decay", af.weight_decay, "AdamW decoupled weight decay");
  a->add_option("--clip", af.clip, "gradient norm clip");
  a->add_option("--seed", af.seed, "seed of the data order, augmentation and contacts");
  a->add_option("--checkpoint-every", af.checkpoint_every, "steps between checkpoints");
  a->add_option("--stop-at", af.stop_at, "stop after this step (resumable); default: --steps");
  a->add_flag("--resume", af.resume, "continue from RUN/checkpoint.safetensors");
  a->add_flag(
      "--no-augment", [&](std::int64_t) { af.augment.enabled = false; }, "no augmentation");
  a->add_flag(
      "--quiet", [&](std::int64_t) { af.progress = false; }, "no progress line");
  gmap_train::EvalOptions ev;
  auto* e = app.add_subcommand("eval", "the paper's metrics on a split (Markdown and CSV)");
  e->add_option("--weights", ev.weights, "a model.safetensors")->required();
  e->add_option("--data", ev.data, "dataset folder(s)")->required();
  e->add_option("--split", ev.split, "split to evaluate (train, val, test, all)");
  e->add_option("--out", ev.out, "report path without extension (writes .md and .csv)")->required();
  e->add_option("--title", ev.title, "report title");
  e->add_option("--categories", ev.categories, "only these categories (comma separated)");
  gmap_train::ExportOptions ex;
  auto* x = app.add_subcommand("export", "a checkpoint's model weights as a Gmap weights file");
  x->add_option("--checkpoint", ex.checkpoint, "RUN/checkpoint.safetensors of a seg/para run")
      ->required();
  x->add_option("--out", ex.out, "weights file to write (W.safetensors)")->required();
  x->add_option("--dtype", ex.dtype, "f32 (exact, the default) or f16")
      ->check(CLI::IsMember({"f16", "f32"}));
  gmap_train::PretrainOptions pre;
  std::string pre_config = "tiny";
  auto* pt = app.add_subcommand("pretrain", "Point-MAE pre-training of the MSFE's first scale");
  pt->add_option("--shapes", pre.shapes, "folder(s) of .obj/.off/.txt shapes or gmap-data sets")
      ->required();
  pt->add_option("--out", pre.out, "run folder (checkpoint, log.csv, model.safetensors)")
      ->required();
  pt->add_option("--config", pre_config, "tiny, base, or a Config string (key=value;...)");
  pt->add_option("--steps", pre.steps, "optimizer steps");
  pt->add_option("--warmup", pre.warmup, "linear warm-up steps");
  pt->add_option("--batch", pre.batch, "clouds per step (gradients accumulated)");
  pt->add_option("--lr", pre.lr, "peak learning rate (AdamW)");
  pt->add_option("--min-lr", pre.min_lr, "final learning rate of the cosine");
  pt->add_option("--weight-decay", pre.weight_decay, "AdamW decoupled weight decay");
  pt->add_option("--clip", pre.clip, "gradient norm clip");
  pt->add_option("--mask-ratio", pre.mask_ratio, "fraction of the first scale's patches hidden");
  pt->add_option("--decoder-depth", pre.decoder_depth, "decoder blocks");
  pt->add_option("--seed", pre.seed, "seed of the weights, shape order, points and masks");
  pt->add_option("--checkpoint-every", pre.checkpoint_every, "steps between checkpoints");
  pt->add_option("--stop-at", pre.stop_at, "stop after this step (resumable); default: --steps");
  pt->add_flag("--resume", pre.resume, "continue from RUN/checkpoint.safetensors");
  pt->add_flag(
      "--no-augment", [&](std::int64_t) { pre.augment = false; }, "no rotation/scale");
  pt->add_flag(
      "--quiet", [&](std::int64_t) { pre.progress = false; }, "no progress line");
  CLI11_PARSE(app, argc, argv);
  try {
    if (*s) {
      seg.config = parse_config(seg_config);
      gmap_train::finetune(seg);
    } else if (*p) {
      para.config = parse_config(para_config);
      para.seg = false;
      gmap_train::finetune(para);
    } else if (*a) {
      gmap_train::afford(af);
    } else if (*e) {
      gmap_train::evaluate(ev);
    } else if (*pt) {
      pre.config = parse_config(pre_config);
      gmap_train::pretrain(pre);
    } else if (*x) {
      const auto step = gmap_train::export_weights(ex);
      std::fprintf(stderr, "exported step %lld to %s\n", static_cast<long long>(step),
                   ex.out.c_str());
    }
  } catch (const std::exception& err) {
    // "[gmap] gmap-train export: ..." reads "gmap-train export: ..."; other errors get the
    // tool's name in front ("gmap-train: load_training_state: ...").
    std::string message = err.what();
    if (message.rfind("[gmap] ", 0) == 0) message.erase(0, 7);
    if (message.rfind("gmap-train", 0) != 0) message = "gmap-train: " + message;
    std::fprintf(stderr, "%s\n", message.c_str());
    return 1;
  }
  return 0;
}
