// Checks Kubernetes manifests against the Kubernetes API schema without a cluster: every YAML
// document is validated with the JSON schema that the npm package kubernetes-models generates
// from the Kubernetes OpenAPI spec (types, enums, required fields), and, as the API server's
// strict field validation would, any field the schema does not define is an error.
//   node validate.mjs [--modules DIR] FILE.yaml...
// DIR is the node_modules folder holding kubernetes-models and yaml (default: the one beside
// this file, made by `npm ci` here; tools/setup.sh installs one into BUILD_DIR/k8s-validate).
// Prints one line per document; exits 0 when all are valid, 1 when one is not, 2 on bad usage.
import { readFileSync, existsSync } from "node:fs";
import { dirname, join, resolve } from "node:path";
import { fileURLToPath, pathToFileURL } from "node:url";

function Usage(message) {
  console.error(`validate.mjs: ${message}`);
  console.error("usage: node validate.mjs [--modules NODE_MODULES_DIR] FILE.yaml...");
  process.exit(2);
}

const args = process.argv.slice(2);
let modules = join(dirname(fileURLToPath(import.meta.url)), "node_modules");
const files = [];
for (let i = 0; i < args.length; ++i) {
  if (args[i] === "--modules") {
    if (i + 1 >= args.length) Usage("--modules needs a folder");
    modules = resolve(args[++i]);
  } else {
    files.push(args[i]);
  }
}
if (files.length === 0) Usage("no manifest given");
if (!existsSync(join(modules, "kubernetes-models", "package.json"))) {
  Usage(`${modules}: no kubernetes-models here (run npm ci in tools/cluster/k8s_validate)`);
}
const Import = (path) => import(pathToFileURL(join(modules, path)).href);
const { parseAllDocuments } = await Import("yaml/dist/index.js");

// "batch/v1" -> ["batch/v1", "IoK8sApiBatchV1"]; "v1" -> ["v1", "IoK8sApiCoreV1"].
function ModelPaths(api_version) {
  const parts = api_version.split("/");
  const group = parts.length === 2 ? parts[0].split(".")[0] : "core";
  const version = parts[parts.length - 1];
  const Cap = (s) => s.charAt(0).toUpperCase() + s.slice(1);
  return [api_version, `IoK8sApi${Cap(group)}${Cap(version)}`];
}

// A deep copy of `value` whose objects note which of their keys the schema validator read; a key
// it never read is one the schema does not know.
function Tracked(value, path, reads) {
  if (Array.isArray(value)) return value.map((v, i) => Tracked(v, `${path}/${i}`, reads));
  if (value === null || typeof value !== "object") return value;
  const read = new Set();
  const copy = {};
  for (const [k, v] of Object.entries(value)) copy[k] = Tracked(v, `${path}/${k}`, reads);
  reads.push({ path, keys: Object.keys(value), read });
  return new Proxy(copy, {
    get(target, key, receiver) {
      if (typeof key === "string") read.add(key);
      return Reflect.get(target, key, receiver);
    },
    getOwnPropertyDescriptor(target, key) {
      if (typeof key === "string") read.add(key);
      return Reflect.getOwnPropertyDescriptor(target, key);
    },
  });
}

// Schema errors and unknown fields of one object, as "/path: what" lines.
function Problems(obj, Model, schema) {
  const problems = [];
  try {
    new Model(obj).validate();
  } catch (e) {
    problems.push(...String(e.message).split("\n").filter((l) => l.trim() !== ""));
  }
  const reads = [];
  schema.validate(Tracked(obj, "", reads));
  for (const { path, keys, read } of reads) {
    for (const k of keys) if (!read.has(k)) problems.push(`${path}/${k}: unknown field`);
  }
  return problems;
}

let failed = 0;
for (const file of files) {
  let text;
  try {
    text = readFileSync(file, "utf8");
  } catch (e) {
    console.error(`${file}: cannot read: ${e.message}`);
    process.exit(2);
  }
  const docs = parseAllDocuments(text);
  for (const [n, doc] of docs.entries()) {
    const where = `${file}: document ${n + 1}`;
    if (doc.errors.length > 0) {
      console.log(`${where}: invalid YAML: ${doc.errors[0].message.split("\n")[0]}`);
      ++failed;
      continue;
    }
    const obj = doc.toJS();
    if (obj === null || typeof obj !== "object" || typeof obj.apiVersion !== "string" ||
        typeof obj.kind !== "string") {
      console.log(`${where}: not a Kubernetes object (apiVersion and kind are required)`);
      ++failed;
      continue;
    }
    const [dir, prefix] = ModelPaths(obj.apiVersion);
    let Model, schema;
    try {
      Model = (await Import(`kubernetes-models/${dir}/index.js`))[obj.kind];
      schema = await Import(`kubernetes-models/_schemas/${prefix}${obj.kind}.js`);
    } catch {
      Model = undefined;
    }
    if (Model === undefined) {
      console.log(`${where}: ${obj.apiVersion} ${obj.kind} is not a kind the schema knows`);
      ++failed;
      continue;
    }
    const name = obj.metadata?.name ?? "(no name)";
    const problems = Problems(obj, Model, schema);
    if (problems.length === 0) {
      console.log(`${where}: ${obj.kind} ${name}: valid`);
    } else {
      ++failed;
      for (const p of problems) console.log(`${where}: ${obj.kind} ${name}: ${p}`);
    }
  }
}
process.exit(failed > 0 ? 1 : 0);
